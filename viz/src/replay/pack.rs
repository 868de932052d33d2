//! The packed integer lists of the replay page's data, and their decoder's twin in Rust.
//!
//! A run of a thousand robots has hundreds of thousands of radio links per step; as JSON pairs
//! (`[12,345],`) that is about ten bytes a link and twenty megabytes a page. Packed, a list of
//! non-negative integers is a string of variable-length digits: each character carries five
//! bits of the number (least significant first) and says whether more follow, in an alphabet
//! of 64 characters that need no escaping in JSON or HTML. Sorted lists are written as the gaps
//! between their items, so a dense, sorted list costs about one character an item.
//!
//! `viz/assets/replay.js` (`unpack`) reads them; [`unpack`] here is what the tests decode with.

/// Digit `d` (0..64): bit 5 says that another digit follows, bits 0-4 are five bits of the
/// number. The characters are safe inside a JSON string, an HTML element and a JS source.
const DIGITS: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

fn push_number(out: &mut String, mut value: u64) {
    loop {
        let low = (value & 31) as usize;
        value >>= 5;
        if value == 0 {
            out.push(DIGITS[low] as char);
            return;
        }
        out.push(DIGITS[low | 32] as char);
    }
}

/// Non-negative integers as they are.
pub fn pack(values: impl IntoIterator<Item = u64>) -> String {
    let mut out = String::new();
    for value in values {
        push_number(&mut out, value);
    }
    out
}

/// A sorted list without repeats, as its first item and the gaps (each at least 1) minus one.
/// The caller sorts and removes repeats; a list that is not increasing is a bug here.
pub fn pack_increasing(values: &[u64]) -> String {
    debug_assert!(values.windows(2).all(|w| w[0] < w[1]), "pack_increasing needs a strictly increasing list");
    let mut out = String::new();
    let mut previous: Option<u64> = None;
    for &value in values {
        match previous {
            None => push_number(&mut out, value),
            Some(p) => push_number(&mut out, value.saturating_sub(p).saturating_sub(1)),
        }
        previous = Some(value);
    }
    out
}

/// Any integers, each as the zigzag code of its difference from the one before (0, -1, 1, -2,
/// ... as 0, 1, 2, 3, ...): lists that wander a little stay short.
pub fn pack_deltas(values: impl IntoIterator<Item = i64>) -> String {
    let mut out = String::new();
    let mut previous = 0i64;
    for value in values {
        let delta = value.wrapping_sub(previous);
        push_number(&mut out, ((delta << 1) ^ (delta >> 63)) as u64);
        previous = value;
    }
    out
}

/// A list as runs of equal values: `value, count - 1` per run.
pub fn pack_runs(values: &[u64]) -> String {
    let mut out = String::new();
    let mut i = 0;
    while i < values.len() {
        let run = values[i..].iter().take_while(|&&v| v == values[i]).count();
        push_number(&mut out, values[i]);
        push_number(&mut out, run as u64 - 1);
        i += run;
    }
    out
}

/// The shorter of [`pack`] (after a `d`) and [`pack_runs`] (after an `r`; ties go to `d`): a
/// robot's partial map is often the whole graph from the first step on, thousands of equal
/// values, and otherwise a jumble that runs would double.
pub fn pack_either(values: &[u64]) -> String {
    let dense = pack(values.iter().copied());
    let runs = pack_runs(values);
    if runs.len() < dense.len() {
        format!("r{runs}")
    } else {
        format!("d{dense}")
    }
}

/// The list [`pack_either`] wrote.
pub fn unpack_either(text: &str) -> Option<Vec<u64>> {
    if let Some(dense) = text.strip_prefix('d') {
        return unpack(dense);
    }
    let numbers = unpack(text.strip_prefix('r')?)?;
    if numbers.len() % 2 != 0 {
        return None;
    }
    let mut values = Vec::new();
    for pair in numbers.chunks(2) {
        values.extend(std::iter::repeat_n(pair[0], pair[1] as usize + 1));
    }
    Some(values)
}

/// The numbers of [`pack`] (and the raw digits of the others); `None` for a character outside
/// the alphabet or a number cut short.
pub fn unpack(text: &str) -> Option<Vec<u64>> {
    let mut values = Vec::new();
    let (mut value, mut shift) = (0u64, 0u32);
    let mut open = false;
    for byte in text.bytes() {
        let digit = DIGITS.iter().position(|&d| d == byte)? as u64;
        value |= (digit & 31) << shift;
        if digit & 32 != 0 {
            shift += 5;
            open = true;
            if shift > 60 {
                return None;
            }
        } else {
            values.push(value);
            (value, shift, open) = (0, 0, false);
        }
    }
    if open {
        None
    } else {
        Some(values)
    }
}

/// The list [`pack_increasing`] wrote.
pub fn unpack_increasing(text: &str) -> Option<Vec<u64>> {
    let mut values = unpack(text)?;
    for i in 1..values.len() {
        values[i] = values[i - 1] + values[i] + 1;
    }
    Some(values)
}

/// The list [`pack_deltas`] wrote.
pub fn unpack_deltas(text: &str) -> Option<Vec<i64>> {
    let mut previous = 0i64;
    Some(
        unpack(text)?
            .into_iter()
            .map(|code| {
                let delta = (code >> 1) as i64 ^ -((code & 1) as i64);
                previous = previous.wrapping_add(delta);
                previous
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn small_numbers_take_one_character() {
        assert_eq!(pack([0, 1, 31]), "ABf");
        assert_eq!(pack([32]).len(), 2);
        assert_eq!(unpack(&pack([0, 31, 32, 1 << 40])).unwrap(), vec![0, 31, 32, 1 << 40]);
        assert_eq!(pack_increasing(&[3, 4, 5, 40]), pack([3, 0, 0, 34]));
        assert_eq!(unpack(""), Some(vec![]));
        assert_eq!(unpack("g"), None, "a number cut short");
        assert_eq!(unpack("A!"), None, "a character outside the alphabet");
        assert_eq!(pack_either(&[1; 5000]), format!("r{}", pack([1, 4999])));
        assert_eq!(unpack_either(&pack_either(&[1; 5000])).unwrap(), vec![1; 5000]);
        assert_eq!(pack_either(&[0, 1, 2]), "dABC");
    }

    proptest! {
        #[test]
        fn every_list_comes_back(values in proptest::collection::vec(any::<u64>().prop_map(|v| v >> 4), 0..60)) {
            prop_assert_eq!(unpack(&pack(values.iter().copied())).unwrap(), values.clone());
            let mut sorted = values.clone();
            sorted.sort_unstable();
            sorted.dedup();
            prop_assert_eq!(unpack_increasing(&pack_increasing(&sorted)).unwrap(), sorted);
            let signed: Vec<i64> = values.iter().map(|&v| (v as i64) - (1 << 58)).collect();
            prop_assert_eq!(unpack_deltas(&pack_deltas(signed.iter().copied())).unwrap(), signed);
            let runs: Vec<u64> = values.iter().map(|v| v % 3).collect();
            prop_assert_eq!(unpack_either(&pack_either(&runs)).unwrap(), runs.clone());
            prop_assert_eq!(unpack_either(&pack_either(&values)).unwrap(), values.clone());
        }
    }
}
