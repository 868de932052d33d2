//! A robot's partial map: the nodes it knows (with coordinates), the nodes it has sensed, and
//! the edges it has seen, each with its per-type costs. It only grows.
//!
//! Storage is compact, since a thousand robots may each hold a map of tens of thousands of
//! edges: every known node has a *local index* (the order in which it became known), an edge is
//! its two local ends, its places in two intrusive adjacency lists and a handle to its
//! description (cost tables varint-packed) in an [`EdgePool`] that the agents of a process
//! share, and the sensed nodes form an append-only log (`sensed_log`) whose positions the
//! exchange uses as cursors. About 20 bytes per edge and 40 per node. Nothing is indexed by a
//! peer's ids: a node id is looked up in a hash map, so an id of four billion costs what any
//! other id costs.
//!
//! **Invariant:** everything in a `PartialMap` came from the robot's own observations or from
//! a peer's message and is well formed (`EdgeInfo::is_well_formed`); `version` changes exactly
//! when the map grows.

use crate::pool::{EdgePool, Handle, PoolReader};
use protocol::bits::BitSet;
use protocol::{Digest, EdgeInfo, EdgeList, EdgeRef, MapCounts, MapDelta, NodeId, NodeInfo};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::Arc;
use tcgre::{Cost, Graph};

/// A multiplicative hasher for node ids (lookups only: nothing iterates these maps).
#[derive(Default)]
pub struct IdHasher(u64);

impl Hasher for IdHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ u64::from(b)).wrapping_mul(0x517c_c1b7_2722_0a95);
        }
    }
    fn write_u32(&mut self, value: u32) {
        self.0 = (self.0.rotate_left(5) ^ u64::from(value)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

pub type IdMap<K, V> = HashMap<K, V, BuildHasherDefault<IdHasher>>;

#[derive(Clone, Debug, Default)]
pub struct PartialMap {
    n_types: usize,
    /// Local index to node id and coordinates.
    ids: Vec<NodeId>,
    points: Vec<(f64, f64)>,
    local: IdMap<NodeId, u32>,
    sensed: BitSet,
    /// Local indices of the sensed nodes, in the order they were sensed.
    sensed_log: Vec<u32>,
    digest: Digest,
    /// Local endpoints of every edge, the lower node id first.
    ends: Vec<[u32; 2]>,
    /// Each edge's description in the pool: costs, support count, support ids, c_hat.
    data: Vec<Handle>,
    pool: Arc<EdgePool>,
    /// The edges at each node as intrusive lists: the last edge added at a local node, and per
    /// edge the edge added before it at each of its two ends (`NONE` ends a list). No
    /// allocation per node.
    head: Vec<u32>,
    next_at: Vec<[u32; 2]>,
    version: u64,
}

impl PartialMap {
    /// An empty map with a pool of its own.
    pub fn new(n_types: usize) -> PartialMap {
        PartialMap { n_types, ..PartialMap::default() }
    }

    /// An empty map whose edge descriptions go to `pool`.
    pub fn with_pool(n_types: usize, pool: Arc<EdgePool>) -> PartialMap {
        PartialMap { n_types, pool, ..PartialMap::default() }
    }

    pub fn n_types(&self) -> usize {
        self.n_types
    }

    /// Merges a delta by the one merge rule (`protocol::rules`); returns whether the map grew.
    /// Malformed items (an edge whose endpoints are not ordered or not known, or whose cost
    /// table has the wrong size; a sensed node that is not known; a coordinate that is not
    /// finite) are skipped and counted.
    pub fn merge(&mut self, delta: &MapDelta) -> MergeOutcome {
        // A thousand robots each hold a map: grow by a quarter, not by doubling.
        grow(&mut self.ids, delta.nodes.len());
        grow(&mut self.points, delta.nodes.len());
        grow(&mut self.head, delta.nodes.len());
        grow(&mut self.ends, delta.edges.len());
        grow(&mut self.data, delta.edges.len());
        grow(&mut self.next_at, delta.edges.len());
        grow(&mut self.sensed_log, delta.sensed.len());
        // New edges are added at once and their descriptions put in the pool in one go.
        let first_new = self.ends.len();
        let n_types = self.n_types;
        let mut merging = Merging { map: self, grew: false, bytes: Vec::new(), bounds: vec![0] };
        let rejected = delta.merge_into(n_types, &mut merging);
        let Merging { mut grew, bytes, bounds, .. } = merging;
        if self.ends.len() > first_new {
            let handles = self.pool.intern_all(bounds.windows(2).map(|w| &bytes[w[0]..w[1]]));
            self.data[first_new..].copy_from_slice(&handles);
            grew = true;
        }
        if grew {
            self.version += 1;
        }
        MergeOutcome { grew, rejected }
    }

    fn add_node(&mut self, id: NodeId, point: (f64, f64)) -> bool {
        if self.local.contains_key(&id) {
            return false;
        }
        let local = self.ids.len() as u32;
        self.ids.push(id);
        self.points.push(point);
        self.head.push(NONE);
        self.local.insert(id, local);
        true
    }

    fn add_edge(&mut self, a: u32, b: u32, handle: Handle) {
        let index = self.ends.len() as u32;
        self.ends.push([a, b]);
        self.data.push(handle);
        self.next_at.push([self.head[a as usize], self.head[b as usize]]);
        self.head[a as usize] = index;
        self.head[b as usize] = index;
    }

    pub fn version(&self) -> u64 {
        self.version
    }

    /// Sizes (known nodes, sensed nodes, edges): equal sizes mean equal maps for one robot,
    /// since its map only grows.
    pub fn size(&self) -> (usize, usize, usize) {
        (self.ids.len(), self.sensed_log.len(), self.ends.len())
    }

    pub fn counts(&self) -> MapCounts {
        MapCounts { nodes: self.ids.len() as u32, sensed: self.sensed_log.len() as u32, edges: self.ends.len() as u32 }
    }

    /// The digest of the sensed set.
    pub fn digest(&self) -> Digest {
        self.digest
    }

    pub fn knows(&self, node: NodeId) -> bool {
        self.local.contains_key(&node)
    }

    pub fn point(&self, node: NodeId) -> Option<(f64, f64)> {
        self.local.get(&node).map(|&l| self.points[l as usize])
    }

    pub fn is_sensed(&self, node: NodeId) -> bool {
        self.local.get(&node).is_some_and(|&l| self.sensed.contains(l as usize))
    }

    /// Known but never sensed: the only sub-goal candidates (in no particular order).
    pub fn frontier(&self) -> impl Iterator<Item = NodeId> + '_ {
        (0..self.ids.len()).filter(|&l| !self.sensed.contains(l)).map(|l| self.ids[l])
    }

    // Local-index access, for the exchange and the planners.

    /// The local index of a known node.
    pub fn local(&self, node: NodeId) -> Option<u32> {
        self.local.get(&node).copied()
    }

    pub fn id(&self, local: u32) -> NodeId {
        self.ids[local as usize]
    }

    pub fn point_of(&self, local: u32) -> (f64, f64) {
        self.points[local as usize]
    }

    pub fn n_nodes(&self) -> usize {
        self.ids.len()
    }

    pub fn sensed_local(&self, local: u32) -> bool {
        self.sensed.contains(local as usize)
    }

    /// Local indices of the sensed nodes in the order they were sensed.
    pub fn sensed_log(&self) -> &[u32] {
        &self.sensed_log
    }

    /// Number of edges; edge indices are `0..n_edges()`, in the order they became known.
    pub fn n_edges(&self) -> usize {
        self.ends.len()
    }

    /// The local indices of an edge's ends, the lower node id first.
    pub fn ends(&self, edge: u32) -> [u32; 2] {
        self.ends[edge as usize]
    }

    /// The edges at a local node: `(edge index, other end)`, the latest first.
    pub fn edges_at(&self, local: u32) -> EdgesAt<'_> {
        EdgesAt { map: self, at: local, edge: self.head[local as usize] }
    }

    fn edge_between(&self, a: u32, b: u32) -> Option<u32> {
        self.edges_at(a).find(|&(_, n)| n == b).map(|(e, _)| e)
    }

    /// Read access to the edges' descriptions, for a batch of look-ups.
    pub fn reader(&self) -> MapReader<'_> {
        MapReader { map: self, pool: self.pool.read() }
    }

    /// Edge `edge` as it goes on the wire (one look-up; use [`PartialMap::reader`] for many).
    pub fn edge_info(&self, edge: u32) -> EdgeInfo {
        self.reader().edge_info(edge)
    }

    /// The whole map as a delta, sorted by node id and edge endpoints (reports and tests).
    pub fn to_delta(&self) -> MapDelta {
        let mut nodes: Vec<NodeInfo> = (0..self.ids.len())
            .map(|l| NodeInfo { id: self.ids[l], x: self.points[l].0, y: self.points[l].1 })
            .collect();
        nodes.sort_by_key(|n| n.id);
        let mut sensed: Vec<NodeId> = self.sensed_log.iter().map(|&l| self.ids[l as usize]).collect();
        sensed.sort_unstable();
        let reader = self.reader();
        let mut order: Vec<u32> = (0..self.ends.len() as u32).collect();
        order.sort_by_key(|&e| {
            let [a, b] = self.ends[e as usize];
            (self.ids[a as usize], self.ids[b as usize])
        });
        let mut edges = EdgeList::new();
        for e in order {
            reader.push_edge(e, &mut edges);
        }
        MapDelta { nodes, sensed, edges }
    }

    /// The map as a solver graph ([`MapGraph`]).
    pub fn graph(&self) -> MapGraph {
        MapGraph::build(self)
    }

    /// Euclidean distance between two known nodes, in fixed point.
    pub fn distance(&self, a: NodeId, b: NodeId) -> Option<Cost> {
        let (pa, pb) = (self.point(a)?, self.point(b)?);
        Some(tcgre::cost_from_f64(((pa.0 - pb.0).powi(2) + (pa.1 - pb.1).powi(2)).sqrt()))
    }

    /// The pool this map's edge descriptions are in.
    pub fn pool(&self) -> &Arc<EdgePool> {
        &self.pool
    }

    /// Bytes this map holds on the heap, without the shared pool (an estimate).
    pub fn heap_bytes(&self) -> usize {
        self.ids.capacity() * 4
            + self.points.capacity() * 16
            + self.local.capacity() * 9
            + self.sensed.heap_bytes()
            + self.sensed_log.capacity() * 4
            + self.ends.capacity() * 8
            + self.data.capacity() * 4
            + self.head.capacity() * 4
            + self.next_at.capacity() * 8
    }
}

/// The end of an intrusive list.
const NONE: u32 = u32::MAX;

/// Makes room for `additional` more items, growing by at least a quarter of the length.
fn grow<T>(items: &mut Vec<T>, additional: usize) {
    let needed = items.len() + additional;
    if needed > items.capacity() {
        items.reserve_exact(additional.max(items.len() / 4).max(16));
    }
}

/// Iterator over the edges at one node ([`PartialMap::edges_at`]).
pub struct EdgesAt<'m> {
    map: &'m PartialMap,
    at: u32,
    edge: u32,
}

impl Iterator for EdgesAt<'_> {
    type Item = (u32, u32);

    fn next(&mut self) -> Option<(u32, u32)> {
        if self.edge == NONE {
            return None;
        }
        let edge = self.edge;
        let [a, b] = self.map.ends[edge as usize];
        let side = usize::from(a != self.at);
        self.edge = self.map.next_at[edge as usize][side];
        Some((edge, if side == 0 { b } else { a }))
    }
}

/// A partial map as a TCGRE graph. Solvers need dense node indices. As long as the known ids
/// are not much sparser than the map, graph index = node id (`0..=` the highest known id; the
/// unknown ids in between are isolated nodes), exactly as the solvers always saw a partial map.
/// Otherwise (a peer naming node four billion, say) the known nodes and the unknown support
/// nodes below the highest known id are numbered in id order, so that every tie the solvers
/// break by node index or edge index falls the same way. Edges are sorted by their endpoints'
/// ids.
#[derive(Clone, Debug)]
pub struct MapGraph {
    pub graph: Graph,
    /// Graph index to node id; `None` when they are equal.
    ids: Option<Vec<NodeId>>,
    index: IdMap<NodeId, u32>,
}

impl MapGraph {
    fn build(map: &PartialMap) -> MapGraph {
        let Some(max_known) = map.ids.iter().map(|n| n.0).max() else {
            return MapGraph { graph: Graph::new(0, map.n_types, Vec::new()), ids: None, index: IdMap::default() };
        };
        let reader = map.reader();
        let mut edges: Vec<EdgeInfo> = (0..map.ends.len() as u32).map(|e| reader.edge_info(e)).collect();
        drop(reader);
        edges.sort_by_key(EdgeInfo::key);
        let dense = (max_known as usize) < 4 * map.ids.len() + 64;
        let (n_nodes, ids, index) = if dense {
            (max_known as usize + 1, None, IdMap::default())
        } else {
            let mut ids: Vec<NodeId> = map.ids.clone();
            for edge in &edges {
                ids.extend(edge.support.iter().filter(|s| s.0 <= max_known && !map.knows(**s)));
            }
            ids.sort_unstable();
            ids.dedup();
            let index: IdMap<NodeId, u32> = ids.iter().enumerate().map(|(i, &id)| (id, i as u32)).collect();
            (ids.len(), Some(ids), index)
        };
        let to_index = |id: NodeId| -> Option<u32> {
            if dense {
                (id.0 <= max_known).then_some(id.0)
            } else {
                index.get(&id).copied()
            }
        };
        let edges = edges
            .into_iter()
            .map(|e| {
                let support: Vec<u32> = e.support.iter().filter_map(|&s| to_index(s)).collect();
                let c_hat = if support.is_empty() { Vec::new() } else { e.c_hat };
                let (u, v) = (to_index(e.u).expect("a known node"), to_index(e.v).expect("a known node"));
                tcgre::Edge { u, v, cost: e.cost, support, c_hat }
            })
            .collect();
        MapGraph { graph: Graph::new(n_nodes, map.n_types, edges), ids, index }
    }

    /// The graph index of a node, if the graph has it.
    pub fn index(&self, node: NodeId) -> Option<u32> {
        match &self.ids {
            None => ((node.0 as usize) < self.graph.n_nodes).then_some(node.0),
            Some(_) => self.index.get(&node).copied(),
        }
    }

    /// The node id of a graph index.
    pub fn id(&self, index: u32) -> NodeId {
        match &self.ids {
            None => NodeId(index),
            Some(ids) => ids[index as usize],
        }
    }
}

/// Read access to a map's edges ([`PartialMap::reader`]): holds the pool for reading.
pub struct MapReader<'m> {
    map: &'m PartialMap,
    pool: PoolReader<'m>,
}

impl MapReader<'_> {
    /// The cost of edge `edge` for `robot_type` crossing alone.
    pub fn edge_cost(&self, edge: u32, robot_type: usize) -> Cost {
        let bytes = self.pool.get(self.map.data[edge as usize]);
        let mut at = 0;
        let mut cost = 0;
        for _ in 0..=robot_type {
            cost = get_signed(bytes, &mut at);
        }
        cost
    }

    /// Edge `edge` as a robot of `robot_type` sees it, without allocating: appends its support
    /// nodes' ids to `support` and, when it has any, the supported costs with this type as the
    /// receiver (one per supporter type) to `c_hat`; returns its cost crossing alone and the
    /// number of support nodes.
    pub fn edge_for_type(
        &self,
        edge: u32,
        robot_type: usize,
        support: &mut Vec<u32>,
        c_hat: &mut Vec<i64>,
    ) -> (Cost, usize) {
        let n_types = self.map.n_types;
        let bytes = self.pool.get(self.map.data[edge as usize]);
        let mut at = 0;
        let mut cost = 0;
        for t in 0..n_types {
            let c = get_signed(bytes, &mut at);
            if t == robot_type {
                cost = c;
            }
        }
        let n_support = get(bytes, &mut at) as usize;
        for _ in 0..n_support {
            support.push(get(bytes, &mut at) as u32);
        }
        if n_support > 0 {
            for receiver in 0..n_types {
                for _ in 0..n_types {
                    let c = get_signed(bytes, &mut at);
                    if receiver == robot_type {
                        c_hat.push(c);
                    }
                }
            }
        }
        (cost, n_support)
    }

    /// Edge `edge` as it goes on the wire.
    pub fn edge_info(&self, edge: u32) -> EdgeInfo {
        let mut list = EdgeList::new();
        self.push_edge(edge, &mut list);
        list.last().expect("just pushed").to_info()
    }

    /// Appends edge `edge` to `list`, as it goes on the wire, built in place.
    pub fn push_edge(&self, edge: u32, list: &mut EdgeList) {
        let map = self.map;
        let [a, b] = map.ends[edge as usize];
        let bytes = self.pool.get(map.data[edge as usize]);
        list.push_with(map.ids[a as usize], map.ids[b as usize], |w| {
            let mut at = 0;
            for _ in 0..map.n_types {
                w.cost(get_signed(bytes, &mut at));
            }
            let n_support = get(bytes, &mut at) as usize;
            for _ in 0..n_support {
                w.support(NodeId(get(bytes, &mut at) as u32));
            }
            let n_c_hat = if n_support == 0 { 0 } else { map.n_types * map.n_types };
            for _ in 0..n_c_hat {
                w.c_hat(get_signed(bytes, &mut at));
            }
        });
    }
}

/// An edge's description as the pool keeps it: costs, support count, support ids, c_hat.
/// A merge in progress: the map, and the descriptions of its new edges, interned in one go
/// when the delta is through.
struct Merging<'a> {
    map: &'a mut PartialMap,
    grew: bool,
    bytes: Vec<u8>,
    bounds: Vec<usize>,
}

impl protocol::rules::MergeTarget for Merging<'_> {
    fn knows(&self, node: NodeId) -> bool {
        self.map.local.contains_key(&node)
    }

    fn add_node(&mut self, node: &NodeInfo) {
        if self.map.add_node(node.id, (node.x, node.y)) {
            self.grew = true;
        }
    }

    fn add_edge(&mut self, edge: &EdgeRef<'_>) {
        let (a, b) = (self.map.local[&edge.u], self.map.local[&edge.v]);
        if self.map.edge_between(a, b).is_some() {
            return;
        }
        self.map.add_edge(a, b, 0);
        describe(edge, &mut self.bytes);
        self.bounds.push(self.bytes.len());
    }

    fn add_sensed(&mut self, node: NodeId) {
        let local = self.map.local[&node];
        if self.map.sensed.insert(local as usize) {
            self.map.sensed_log.push(local);
            self.map.digest.add(node);
            self.grew = true;
        }
    }
}

fn describe(edge: &EdgeRef<'_>, bytes: &mut Vec<u8>) {
    for &cost in edge.cost {
        put_signed(bytes, cost);
    }
    put(bytes, edge.support.len() as u64);
    for support in edge.support {
        put(bytes, u64::from(support.0));
    }
    for &c in edge.c_hat {
        put_signed(bytes, c);
    }
}

/// What a merge did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MergeOutcome {
    pub grew: bool,
    /// Items skipped as malformed.
    pub rejected: u32,
}

pub(crate) fn put(arena: &mut Vec<u8>, mut value: u64) {
    loop {
        let byte = (value & 0x7f) as u8;
        value >>= 7;
        if value == 0 {
            arena.push(byte);
            return;
        }
        arena.push(byte | 0x80);
    }
}

fn put_signed(arena: &mut Vec<u8>, value: i64) {
    put(arena, ((value << 1) ^ (value >> 63)) as u64);
}

pub(crate) fn get(arena: &[u8], at: &mut usize) -> u64 {
    let mut value = 0u64;
    let mut shift = 0;
    loop {
        let byte = arena[*at];
        *at += 1;
        value |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return value;
        }
        shift += 7;
    }
}

fn get_signed(arena: &[u8], at: &mut usize) -> i64 {
    let raw = get(arena, at);
    ((raw >> 1) as i64) ^ -((raw & 1) as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(id: u32, x: f64) -> NodeInfo {
        NodeInfo { id: NodeId(id), x, y: 0.0 }
    }

    fn edge(u: u32, v: u32) -> EdgeInfo {
        EdgeInfo { u: NodeId(u), v: NodeId(v), cost: vec![10], support: vec![], c_hat: vec![] }
    }

    fn delta(nodes: &[u32], sensed: &[u32], edges: &[(u32, u32)]) -> MapDelta {
        MapDelta {
            nodes: nodes.iter().map(|&n| node(n, n as f64)).collect(),
            sensed: sensed.iter().map(|&n| NodeId(n)).collect(),
            edges: edges.iter().map(|&(u, v)| edge(u, v)).collect(),
        }
    }

    #[test]
    fn a_map_only_grows_and_its_version_follows() {
        let mut map = PartialMap::new(1);
        assert!(map.merge(&delta(&[0, 1], &[0], &[(0, 1)])).grew);
        assert_eq!(map.version(), 1);
        assert!(!map.merge(&delta(&[0, 1], &[0], &[(0, 1)])).grew, "the same items again change nothing");
        assert_eq!(map.version(), 1);
        assert!(map.merge(&delta(&[2], &[1], &[(1, 2)])).grew);
        assert_eq!(map.size(), (3, 2, 2));
        assert_eq!(map.frontier().collect::<Vec<_>>(), vec![NodeId(2)]);
        assert_eq!(map.digest(), Digest::of([NodeId(1), NodeId(0)]));
    }

    #[test]
    fn malformed_items_are_skipped_and_counted() {
        let mut map = PartialMap::new(1);
        let mut bad = delta(&[0, 1], &[5], &[(1, 0)]);
        bad.edges
            .push(EdgeInfo { u: NodeId(0), v: NodeId(1), cost: vec![1, 2], support: vec![], c_hat: vec![] }.view());
        bad.edges.push(edge(0, 9).view());
        bad.nodes.push(NodeInfo { id: NodeId(3), x: f64::NAN, y: 0.0 });
        let outcome = map.merge(&bad);
        assert_eq!(
            outcome.rejected, 5,
            "unordered edge, wrong cost table, unknown endpoint, unknown sensed node, NaN coordinate"
        );
        assert_eq!(map.size(), (2, 0, 0));
    }

    #[test]
    fn huge_ids_cost_nothing_special() {
        let mut map = PartialMap::new(1);
        map.merge(&delta(&[4_000_000_000, 3], &[4_000_000_000], &[(3, 4_000_000_000)]));
        assert!(map.heap_bytes() < 10_000, "{}", map.heap_bytes());
        let graph = map.graph();
        assert_eq!(graph.graph.n_nodes, 2);
        assert_eq!(graph.id(1), NodeId(4_000_000_000));
        assert_eq!(graph.index(NodeId(3)), Some(0));
    }

    #[test]
    fn edges_round_trip_through_the_arena() {
        let mut map = PartialMap::new(2);
        let risky = EdgeInfo {
            u: NodeId(1),
            v: NodeId(7),
            cost: vec![3_000_000, 0],
            support: vec![NodeId(2), NodeId(900)],
            c_hat: vec![1, -0, 1 << 40, 4],
        };
        map.merge(&MapDelta {
            nodes: vec![node(7, 0.5), node(1, 0.25)],
            sensed: vec![NodeId(1)],
            edges: vec![risky.clone()].into(),
        });
        assert_eq!(map.edge_info(0), risky);
        assert_eq!(map.reader().edge_cost(0, 0), 3_000_000);
        assert_eq!(map.reader().edge_cost(0, 1), 0);
        assert_eq!(map.to_delta().edges, vec![risky]);
    }

    #[test]
    fn the_solver_graph_uses_global_ids_with_unknown_ids_isolated() {
        let mut map = PartialMap::new(1);
        let mut d = delta(&[3, 7], &[3], &[(3, 7)]);
        let mut edges = d.edges.to_vec();
        edges[0].support = vec![5, 9].into_iter().map(NodeId).collect();
        edges[0].c_hat = vec![4];
        d.edges = edges.into();
        map.merge(&d);
        let graph = map.graph();
        assert_eq!(graph.graph.n_nodes, 8);
        assert_eq!(graph.graph.neighbours(3), &[(7, 0)]);
        assert!(graph.graph.neighbours(5).is_empty());
        // Support 5 is below the highest known id and kept; 9 is not.
        assert_eq!(graph.graph.edges[0].support, vec![5]);
        assert_eq!((graph.index(NodeId(7)), graph.index(NodeId(8)), graph.id(7)), (Some(7), None, NodeId(7)));
    }

    #[test]
    fn sparse_ids_are_numbered_in_id_order_keeping_unknown_low_supports() {
        let mut map = PartialMap::new(1);
        let mut d = delta(&[70_000, 3], &[3], &[(3, 70_000)]);
        let mut edges = d.edges.to_vec();
        edges[0].support = vec![5, 90_000].into_iter().map(NodeId).collect();
        edges[0].c_hat = vec![4];
        d.edges = edges.into();
        map.merge(&d);
        let graph = map.graph();
        assert_eq!(graph.graph.n_nodes, 3, "3, 5 (an unknown support below the highest known id), 70000");
        assert_eq!(graph.graph.neighbours(0), &[(2, 0)]);
        assert_eq!(graph.graph.edges[0].support, vec![1]);
        assert_eq!(graph.id(2), NodeId(70_000));
    }
}
