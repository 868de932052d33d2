//! Edge descriptions (costs per type, support set, supported costs) shared by the partial maps
//! of the agents of one process. A thousand robots that each know the same ten thousand edges
//! keep one copy of each description instead of a thousand; each map keeps a handle.
//!
//! Content-addressed: a map gets back exactly the bytes it put in, whoever else put the same
//! bytes in first, so sharing changes no map and no decision, only memory. Handles depend on
//! the order in which descriptions arrived (threads may race to put one in) and are never
//! compared or ordered: they are only ever read through.

use std::collections::HashMap;
use std::sync::{Arc, RwLock, RwLockReadGuard};

/// A handle: where a description starts in the pool.
pub type Handle = u32;

#[derive(Debug, Default)]
struct Inner {
    /// Descriptions, each as a varint length and its bytes.
    arena: Vec<u8>,
    index: HashMap<Box<[u8]>, Handle>,
}

/// The pool. Cheap to share: `Arc<EdgePool>`.
#[derive(Debug, Default)]
pub struct EdgePool {
    inner: RwLock<Inner>,
}

impl EdgePool {
    pub fn new() -> Arc<EdgePool> {
        Arc::new(EdgePool::default())
    }

    /// Puts descriptions in (one lock for all of them) and returns their handles.
    pub fn intern_all<'a>(&self, descriptions: impl Iterator<Item = &'a [u8]>) -> Vec<Handle> {
        let mut inner = self.inner.write().unwrap_or_else(|p| p.into_inner());
        descriptions
            .map(|bytes| {
                if let Some(&handle) = inner.index.get(bytes) {
                    return handle;
                }
                let handle = Handle::try_from(inner.arena.len()).expect("an edge pool below 4 GB");
                crate::map::put(&mut inner.arena, bytes.len() as u64);
                inner.arena.extend_from_slice(bytes);
                inner.index.insert(bytes.into(), handle);
                handle
            })
            .collect()
    }

    /// Read access for a batch of look-ups.
    pub fn read(&self) -> PoolReader<'_> {
        PoolReader { inner: self.inner.read().unwrap_or_else(|p| p.into_inner()) }
    }

    /// Bytes held (descriptions and their index).
    pub fn heap_bytes(&self) -> usize {
        let inner = self.inner.read().unwrap_or_else(|p| p.into_inner());
        inner.arena.capacity() + inner.index.keys().map(|k| k.len() + 16 + 8).sum::<usize>()
    }
}

/// Read access to a pool.
pub struct PoolReader<'p> {
    inner: RwLockReadGuard<'p, Inner>,
}

impl PoolReader<'_> {
    /// The bytes of a description.
    pub fn get(&self, handle: Handle) -> &[u8] {
        let mut at = handle as usize;
        let len = crate::map::get(&self.inner.arena, &mut at) as usize;
        &self.inner.arena[at..at + len]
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
}
