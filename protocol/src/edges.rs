//! A map delta's edges, held in columns.
//!
//! On the wire and in JSON an [`EdgeList`] is exactly a list of [`EdgeInfo`]s: the same bytes,
//! the same schema. In memory it keeps every edge's endpoints, and all edges' costs, support
//! sets and supported costs each in one array with an end offset per edge, instead of three
//! vectors per edge. At 10,000 nodes a robot that learns its group's map receives and sends
//! tens of thousands of edges in a few rounds; as `EdgeInfo`s (80 bytes, and up to three heap
//! blocks each) a decoded round of them took about 2.5 times the room it takes here, and that
//! was most of an agent process's peak.

use crate::{EdgeInfo, NodeId};
use schemars::JsonSchema;
use serde::de::{SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Edges in columns; see the module docs. Built by [`EdgeList::push`] or from `EdgeInfo`s,
/// read by [`EdgeList::iter`] as [`EdgeRef`]s.
#[derive(Clone, Default, PartialEq, Eq)]
pub struct EdgeList {
    ends: Vec<(NodeId, NodeId)>,
    /// Where each edge's costs, support set and supported costs end in the arrays below.
    value_ends: Vec<[u32; 3]>,
    costs: Vec<i64>,
    support: Vec<NodeId>,
    c_hat: Vec<i64>,
}

/// One edge of an [`EdgeList`], borrowed: the fields of an [`EdgeInfo`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename = "EdgeInfo")]
pub struct EdgeRef<'a> {
    pub u: NodeId,
    pub v: NodeId,
    pub cost: &'a [i64],
    pub support: &'a [NodeId],
    pub c_hat: &'a [i64],
}

impl EdgeRef<'_> {
    pub fn key(&self) -> (NodeId, NodeId) {
        (self.u, self.v)
    }

    /// [`EdgeInfo::is_well_formed`], for this edge.
    pub fn is_well_formed(&self, n_types: usize) -> bool {
        self.u < self.v
            && self.cost.len() == n_types
            && self.cost.iter().all(|&c| c >= 0)
            && (self.support.is_empty() == self.c_hat.is_empty())
            && (self.c_hat.is_empty() || self.c_hat.len() == n_types * n_types)
            && self.c_hat.iter().all(|&c| c >= 0)
            && self.support.iter().all(|s| s.0 < u32::MAX)
    }

    /// The edge as an owned [`EdgeInfo`].
    pub fn to_info(&self) -> EdgeInfo {
        EdgeInfo {
            u: self.u,
            v: self.v,
            cost: self.cost.to_vec(),
            support: self.support.to_vec(),
            c_hat: self.c_hat.to_vec(),
        }
    }
}

impl EdgeInfo {
    /// The edge borrowed, as an [`EdgeList`] hands it out.
    pub fn view(&self) -> EdgeRef<'_> {
        EdgeRef { u: self.u, v: self.v, cost: &self.cost, support: &self.support, c_hat: &self.c_hat }
    }
}

/// An offset into one of the arrays. A list holds far fewer than 2^32 values: the codec
/// refuses any message longer than 64 MB.
fn end(len: usize) -> u32 {
    u32::try_from(len).expect("an edge list of fewer than 2^32 values")
}

impl EdgeList {
    pub fn new() -> EdgeList {
        EdgeList::default()
    }

    pub fn len(&self) -> usize {
        self.ends.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    /// Appends an edge (its values are copied).
    pub fn push(&mut self, edge: EdgeRef<'_>) {
        self.costs.extend_from_slice(edge.cost);
        self.support.extend_from_slice(edge.support);
        self.c_hat.extend_from_slice(edge.c_hat);
        self.close(edge.u, edge.v);
    }

    /// Appends the edge from `u` to `v` whose values `write` gives, in any order (reading them
    /// from an encoding, say, without building them first).
    pub fn push_with(&mut self, u: NodeId, v: NodeId, write: impl FnOnce(&mut EdgeWriter<'_>)) {
        write(&mut EdgeWriter { list: self });
        self.close(u, v);
    }

    /// Ends the edge whose values were just appended.
    fn close(&mut self, u: NodeId, v: NodeId) {
        self.ends.push((u, v));
        self.value_ends.push([end(self.costs.len()), end(self.support.len()), end(self.c_hat.len())]);
    }

    /// The last edge.
    pub fn last(&self) -> Option<EdgeRef<'_>> {
        self.get(self.len().checked_sub(1)?)
    }

    /// The `i`-th edge, if there is one.
    pub fn get(&self, i: usize) -> Option<EdgeRef<'_>> {
        let &(u, v) = self.ends.get(i)?;
        let start = if i == 0 { [0; 3] } else { self.value_ends[i - 1] };
        let end = self.value_ends[i];
        let range = |k: usize| start[k] as usize..end[k] as usize;
        Some(EdgeRef {
            u,
            v,
            cost: &self.costs[range(0)],
            support: &self.support[range(1)],
            c_hat: &self.c_hat[range(2)],
        })
    }

    pub fn iter(&self) -> Iter<'_> {
        Iter { list: self, next: 0 }
    }

    /// Keeps the edges for which `keep` holds, in order.
    pub fn retain(&mut self, mut keep: impl FnMut(&EdgeRef<'_>) -> bool) {
        let kept: EdgeList = self.iter().filter(|e| keep(e)).collect();
        *self = kept;
    }

    /// The edges as owned [`EdgeInfo`]s.
    pub fn to_vec(&self) -> Vec<EdgeInfo> {
        self.iter().map(|e| e.to_info()).collect()
    }

    /// Gives back what the arrays hold beyond their values.
    pub fn shrink_to_fit(&mut self) {
        self.ends.shrink_to_fit();
        self.value_ends.shrink_to_fit();
        self.costs.shrink_to_fit();
        self.support.shrink_to_fit();
        self.c_hat.shrink_to_fit();
    }
}

/// The values of the edge [`EdgeList::push_with`] appends.
pub struct EdgeWriter<'a> {
    list: &'a mut EdgeList,
}

impl EdgeWriter<'_> {
    pub fn cost(&mut self, cost: i64) {
        self.list.costs.push(cost);
    }

    pub fn support(&mut self, node: NodeId) {
        self.list.support.push(node);
    }

    pub fn c_hat(&mut self, cost: i64) {
        self.list.c_hat.push(cost);
    }
}

impl std::fmt::Debug for EdgeList {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

/// The edges of an [`EdgeList`], in order.
#[derive(Clone)]
pub struct Iter<'a> {
    list: &'a EdgeList,
    next: usize,
}

impl<'a> Iterator for Iter<'a> {
    type Item = EdgeRef<'a>;

    fn next(&mut self) -> Option<EdgeRef<'a>> {
        let edge = self.list.get(self.next)?;
        self.next += 1;
        Some(edge)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.list.len() - self.next;
        (left, Some(left))
    }
}

impl ExactSizeIterator for Iter<'_> {}

impl<'a> IntoIterator for &'a EdgeList {
    type Item = EdgeRef<'a>;
    type IntoIter = Iter<'a>;
    fn into_iter(self) -> Iter<'a> {
        self.iter()
    }
}

impl<'a> FromIterator<EdgeRef<'a>> for EdgeList {
    fn from_iter<I: IntoIterator<Item = EdgeRef<'a>>>(edges: I) -> EdgeList {
        let mut list = EdgeList::new();
        for edge in edges {
            list.push(edge);
        }
        list
    }
}

impl FromIterator<EdgeInfo> for EdgeList {
    fn from_iter<I: IntoIterator<Item = EdgeInfo>>(edges: I) -> EdgeList {
        let mut list = EdgeList::new();
        for edge in edges {
            list.push(edge.view());
        }
        list
    }
}

impl From<Vec<EdgeInfo>> for EdgeList {
    fn from(edges: Vec<EdgeInfo>) -> EdgeList {
        edges.iter().map(EdgeInfo::view).collect()
    }
}

impl PartialEq<Vec<EdgeInfo>> for EdgeList {
    fn eq(&self, other: &Vec<EdgeInfo>) -> bool {
        self.len() == other.len() && self.iter().zip(other).all(|(a, b)| a == b.view())
    }
}

impl Serialize for EdgeList {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.iter())
    }
}

impl<'de> Deserialize<'de> for EdgeList {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<EdgeList, D::Error> {
        struct Edges;
        impl<'de> Visitor<'de> for Edges {
            type Value = EdgeList;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a sequence of edges")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<EdgeList, A::Error> {
                // No more room than a few thousand edges before they are read: the length is
                // the sender's word (the codec bounds what decoding may claim, not this).
                let mut list = EdgeList::new();
                let hint = seq.size_hint().unwrap_or(0).min(4096);
                list.ends.reserve(hint);
                list.value_ends.reserve(hint);
                while let Some(edge) = seq.next_element::<EdgeInfo>()? {
                    list.push(edge.view());
                }
                list.shrink_to_fit();
                Ok(list)
            }
        }
        deserializer.deserialize_seq(Edges)
    }
}

impl JsonSchema for EdgeList {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        <Vec<EdgeInfo>>::schema_name()
    }

    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        <Vec<EdgeInfo>>::json_schema(generator)
    }

    fn inline_schema() -> bool {
        <Vec<EdgeInfo>>::inline_schema()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{decode, encode};

    fn edges() -> Vec<EdgeInfo> {
        vec![
            EdgeInfo { u: NodeId(0), v: NodeId(1), cost: vec![1, 2], support: vec![], c_hat: vec![] },
            EdgeInfo {
                u: NodeId(1),
                v: NodeId(5),
                cost: vec![3, 4],
                support: vec![NodeId(7)],
                c_hat: vec![5, 6, 7, 8],
            },
            EdgeInfo { u: NodeId(2), v: NodeId(3), cost: vec![], support: vec![NodeId(1), NodeId(2)], c_hat: vec![9] },
        ]
    }

    #[test]
    fn a_list_is_a_list_of_edge_infos_on_the_wire_and_in_json() {
        let infos = edges();
        let list = EdgeList::from(infos.clone());
        assert_eq!(list, infos);
        assert_eq!(list.to_vec(), infos);
        assert_eq!(encode(&list).unwrap(), encode(&infos).unwrap());
        assert_eq!(serde_json::to_string(&list).unwrap(), serde_json::to_string(&infos).unwrap());
        assert_eq!(decode::<EdgeList>(&encode(&infos).unwrap()).unwrap(), list);
        let json = serde_json::to_string(&infos).unwrap();
        assert_eq!(serde_json::from_str::<EdgeList>(&json).unwrap(), list);
        assert_eq!(format!("{list:?}"), format!("{:?}", infos.iter().map(EdgeInfo::view).collect::<Vec<_>>()));
    }

    #[test]
    fn an_edge_is_read_back_with_its_own_values_only() {
        let list = EdgeList::from(edges());
        let second = list.get(1).unwrap();
        assert_eq!(
            (second.u, second.v, second.cost, second.support, second.c_hat),
            (NodeId(1), NodeId(5), &[3, 4][..], &[NodeId(7)][..], &[5, 6, 7, 8][..])
        );
        assert_eq!(list.get(3), None);
        let mut written = EdgeList::new();
        written.push(list.get(0).unwrap());
        written.push_with(NodeId(1), NodeId(5), |w| {
            w.support(NodeId(7));
            for c in [5, 6, 7, 8] {
                w.c_hat(c);
            }
            w.cost(3);
            w.cost(4);
        });
        assert_eq!(written, edges()[..2].to_vec());
        assert_eq!(written.last(), list.get(1));
        let mut kept = list.clone();
        kept.retain(|e| !e.support.is_empty());
        assert_eq!(kept, edges()[1..].to_vec());
        assert!(!list.get(0).unwrap().is_well_formed(3) && list.get(0).unwrap().is_well_formed(2));
    }

    #[test]
    fn a_bad_edge_in_the_bytes_is_an_error_not_a_panic() {
        let mut bytes = encode(&edges()).unwrap();
        bytes.truncate(bytes.len() - 2);
        assert!(decode::<EdgeList>(&bytes).is_err());
        assert!(serde_json::from_str::<EdgeList>(r#"[{"u": 0, "v": 1, "cost": [1]}]"#).is_err());
    }
}
