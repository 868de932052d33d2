//! Edge descriptions (costs per type, support set, supported costs) shared by the partial maps
//! of the agents of one process. A thousand robots that each know the same ten thousand edges
//! keep one copy of each description instead of a thousand; each map keeps a handle.
//!
//! Content-addressed: a map gets back exactly the bytes it put in, whoever else put the same
//! bytes in first, so sharing changes no map and no decision, only memory. A pool of one map
//! ([`EdgePool::private`], an agent process's) keeps no index: a map puts each edge in once,
//! and the index would cost more than the few equal descriptions it finds. Handles depend on
//! the order in which descriptions arrived (threads may race to put one in) and are never
//! compared or ordered: they are only ever read through.

use std::collections::HashMap;
use std::hash::{Hash as _, Hasher as _};
use std::sync::{Arc, RwLock, RwLockReadGuard};

/// A handle: where a description starts in the pool.
pub type Handle = u32;

/// The index holds a hash of each description, not its bytes (those are in the arena once):
/// twelve bytes an entry instead of a boxed copy. Two descriptions with the same hash (never
/// seen; 64 bits) both work: the second goes to `collided`, keyed by its bytes.
#[derive(Debug, Default)]
struct Inner {
    /// Descriptions, each as a varint length and its bytes.
    arena: Vec<u8>,
    /// Whether equal descriptions are looked for (`index` and `collided` stay empty if not).
    shared: bool,
    index: HashMap<u64, Handle>,
    collided: HashMap<Box<[u8]>, Handle>,
}

/// The index's hash of a description: SipHash with fixed keys, the same in every process.
fn digest(bytes: &[u8]) -> u64 {
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    bytes.hash(&mut hasher);
    hasher.finish()
}

impl Inner {
    fn bytes_at(&self, handle: Handle) -> &[u8] {
        let mut at = handle as usize;
        let len = crate::map::get(&self.arena, &mut at) as usize;
        &self.arena[at..at + len]
    }

    fn find(&self, key: u64, bytes: &[u8]) -> Option<Handle> {
        match self.index.get(&key) {
            Some(&handle) if self.bytes_at(handle) == bytes => Some(handle),
            Some(_) => self.collided.get(bytes).copied(),
            None => None,
        }
    }

    fn intern(&mut self, bytes: &[u8]) -> Handle {
        let key = if self.shared { digest(bytes) } else { 0 };
        self.intern_under(key, bytes)
    }

    /// [`Inner::intern`] with the hash given (tests make collisions with it).
    fn intern_under(&mut self, key: u64, bytes: &[u8]) -> Handle {
        if self.shared {
            if let Some(handle) = self.find(key, bytes) {
                return handle;
            }
        }
        let handle = Handle::try_from(self.arena.len()).expect("an edge pool below 4 GB");
        crate::map::put(&mut self.arena, bytes.len() as u64);
        self.arena.extend_from_slice(bytes);
        if !self.shared {
            return handle;
        }
        match self.index.entry(key) {
            std::collections::hash_map::Entry::Vacant(slot) => {
                slot.insert(handle);
            }
            std::collections::hash_map::Entry::Occupied(_) => {
                self.collided.insert(bytes.into(), handle);
            }
        }
        handle
    }
}

/// The pool. Cheap to share: `Arc<EdgePool>`.
#[derive(Debug)]
pub struct EdgePool {
    inner: RwLock<Inner>,
}

impl Default for EdgePool {
    fn default() -> EdgePool {
        EdgePool { inner: RwLock::new(Inner { shared: true, ..Inner::default() }) }
    }
}

impl EdgePool {
    /// A pool for the maps of many agents: equal descriptions are kept once.
    pub fn new() -> Arc<EdgePool> {
        Arc::new(EdgePool::default())
    }

    /// A pool for one map: descriptions are kept as they come, without an index (at 50,000
    /// edges the index was about 1 MB of an agent process's 6).
    pub fn private() -> Arc<EdgePool> {
        Arc::new(EdgePool { inner: RwLock::new(Inner::default()) })
    }

    /// Puts descriptions in (one lock for all of them) and returns their handles.
    pub fn intern_all<'a>(&self, descriptions: impl Iterator<Item = &'a [u8]>) -> Vec<Handle> {
        let mut inner = self.inner.write().unwrap_or_else(|p| p.into_inner());
        descriptions.map(|bytes| inner.intern(bytes)).collect()
    }

    /// Read access for a batch of look-ups.
    pub fn read(&self) -> PoolReader<'_> {
        PoolReader { inner: self.inner.read().unwrap_or_else(|p| p.into_inner()) }
    }

    /// Bytes held (descriptions and their index).
    pub fn heap_bytes(&self) -> usize {
        let inner = self.inner.read().unwrap_or_else(|p| p.into_inner());
        inner.arena.capacity()
            + inner.index.capacity() * 12
            + inner.collided.keys().map(|k| k.len() + 16 + 8).sum::<usize>()
    }
}

/// Read access to a pool.
pub struct PoolReader<'p> {
    inner: RwLockReadGuard<'p, Inner>,
}

impl PoolReader<'_> {
    /// The bytes of a description.
    pub fn get(&self, handle: Handle) -> &[u8] {
        self.inner.bytes_at(handle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_descriptions_share_one_copy_and_read_back_exactly() {
        let pool = EdgePool::new();
        let a: &[u8] = &[1, 2, 3];
        let b: &[u8] = &[4, 5];
        let first = pool.intern_all([a, b, a].into_iter());
        assert_eq!(first[0], first[2]);
        assert_ne!(first[0], first[1]);
        let again = pool.intern_all([b].into_iter());
        assert_eq!(again[0], first[1]);
        let reader = pool.read();
        assert_eq!((reader.get(first[0]), reader.get(first[1])), (a, b));
    }

    #[test]
    fn a_private_pool_keeps_no_index_and_reads_back_exactly() {
        let pool = EdgePool::private();
        let a: &[u8] = &[1, 2, 3];
        let b: &[u8] = &[4, 5];
        let handles = pool.intern_all([a, b, a].into_iter());
        let reader = pool.read();
        assert_eq!(handles.iter().map(|&h| reader.get(h)).collect::<Vec<_>>(), [a, b, a]);
        drop(reader);
        let inner = pool.inner.read().unwrap();
        assert!(inner.index.is_empty() && inner.collided.is_empty());
    }

    /// Two descriptions whose hashes collide still get two handles, each its own bytes back,
    /// and each the same handle when it comes again.
    #[test]
    fn a_hash_collision_keeps_both_descriptions() {
        let mut inner = Inner { shared: true, ..Inner::default() };
        let (a, b): (&[u8], &[u8]) = (&[1, 2, 3], &[9, 9]);
        let handle_a = inner.intern_under(7, a);
        let handle_b = inner.intern_under(7, b);
        assert_ne!(handle_a, handle_b);
        assert_eq!((inner.intern_under(7, a), inner.intern_under(7, b)), (handle_a, handle_b));
        assert_eq!((inner.bytes_at(handle_a), inner.bytes_at(handle_b)), (a, b));
        assert_eq!(inner.collided.len(), 1);
    }
}
