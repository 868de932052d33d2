//! Speed of the full-knowledge TCGRE solvers on paper-style graphs (docs/model.md section 7).
//!
//! The graphs come from a small generator local to this file (it must not depend on the
//! `scenarios` crate): nodes uniform in the unit square, each pair an edge with probability
//! 0.5 (redrawn until connected), 20% of the edges risky with one support node drawn from the
//! neighbours of the endpoints, docs/model.md section 2 default costs for two types (kappa 1.0 / 1.2,
//! rho 3.0 / 1.5, beta 0.5, gamma 0.1), distinct random starts and distinct random goals, robot
//! n of type n mod 2. Every benchmark solves `INSTANCES` instances per iteration; criterion's
//! throughput line gives solves per second.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;
use tcgre::dist::DistanceCache;
use tcgre::jsg::JsgOptions;
use tcgre::{cost_from_f64, Edge, Graph, Node, Problem, Robot};

const INSTANCES: u64 = 8;
const HORIZON: usize = tcgre::rhoca::DEFAULT_HORIZON;

struct SplitMix(tcgre::splitmix::SplitMix64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, bound: usize) -> usize {
        (self.next() % bound as u64) as usize
    }

    /// `count` distinct values below `bound` (partial Fisher-Yates).
    fn distinct(&mut self, bound: usize, count: usize) -> Vec<usize> {
        let mut all: Vec<usize> = (0..bound).collect();
        for i in 0..count {
            let j = i + self.below(bound - i);
            all.swap(i, j);
        }
        all.truncate(count);
        all
    }
}

const KAPPA: [f64; 2] = [1.0, 1.2];
const RHO: [f64; 2] = [3.0, 1.5];
const BETA: f64 = 0.5;
const GAMMA: f64 = 0.1;

fn connected(n_nodes: usize, pairs: &[(usize, usize)]) -> bool {
    let mut adjacency = vec![Vec::new(); n_nodes];
    for &(u, v) in pairs {
        adjacency[u].push(v);
        adjacency[v].push(u);
    }
    let mut seen = vec![false; n_nodes];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(node) = stack.pop() {
        for &next in &adjacency[node] {
            if !seen[next] {
                seen[next] = true;
                stack.push(next);
            }
        }
    }
    seen.iter().all(|&s| s)
}

fn paper_instance(seed: u64, n_nodes: usize, n_robots: usize) -> Problem {
    let mut rng = SplitMix(tcgre::splitmix::SplitMix64(seed));
    let n_types = KAPPA.len();
    let (points, pairs) = loop {
        let points: Vec<(f64, f64)> = (0..n_nodes).map(|_| (rng.unit(), rng.unit())).collect();
        let mut pairs = Vec::new();
        for u in 0..n_nodes {
            for v in u + 1..n_nodes {
                if rng.unit() < 0.5 {
                    pairs.push((u, v));
                }
            }
        }
        if connected(n_nodes, &pairs) {
            break (points, pairs);
        }
    };
    let mut neighbours = vec![Vec::new(); n_nodes];
    for &(u, v) in &pairs {
        neighbours[u].push(v);
        neighbours[v].push(u);
    }
    let n_risky = (pairs.len() as f64 * 0.2).round() as usize;
    let risky = rng.distinct(pairs.len(), n_risky);
    let edges = pairs
        .iter()
        .enumerate()
        .map(|(edge_idx, &(u, v))| {
            let length = ((points[u].0 - points[v].0).powi(2) + (points[u].1 - points[v].1).powi(2)).sqrt();
            let is_risky = risky.contains(&edge_idx);
            let cost_units: Vec<f64> =
                (0..n_types).map(|h| if is_risky { RHO[h] * KAPPA[h] * length } else { KAPPA[h] * length }).collect();
            let (support, c_hat) = if is_risky {
                let mut around: Vec<usize> = neighbours[u].iter().chain(&neighbours[v]).copied().collect();
                around.sort_unstable();
                around.dedup();
                let node = around[rng.below(around.len())] as Node;
                let c_hat = (0..n_types * n_types)
                    .map(|slot| cost_from_f64(BETA * cost_units[slot / n_types] + GAMMA * length))
                    .collect();
                (vec![node], c_hat)
            } else {
                (vec![], vec![])
            };
            Edge {
                u: u as Node,
                v: v as Node,
                cost: cost_units.iter().map(|&c| cost_from_f64(c)).collect(),
                support,
                c_hat,
            }
        })
        .collect();
    let starts = rng.distinct(n_nodes, n_robots);
    let goals = rng.distinct(n_nodes, n_robots);
    let robots = (0..n_robots)
        .map(|n| Robot { robot_type: n % n_types, start: starts[n] as Node, goal: goals[n] as Node, frozen: false })
        .collect();
    Problem { graph: Graph::new(n_nodes, n_types, edges), robots }
}

fn instances(n_nodes: usize, n_robots: usize) -> Vec<Problem> {
    (0..INSTANCES).map(|seed| paper_instance(0x5eed_0000 + seed, n_nodes, n_robots)).collect()
}

fn jsg(c: &mut Criterion) {
    let options = JsgOptions::default();
    let mut group = c.benchmark_group("jsg");
    group.throughput(Throughput::Elements(INSTANCES));
    for (name, n_nodes, n_robots) in [("2 robots 20 nodes", 20, 2), ("3 robots 14 nodes", 14, 3)] {
        let problems = instances(n_nodes, n_robots);
        group.bench_function(name, |b| {
            b.iter(|| {
                for problem in &problems {
                    black_box(tcgre::jsg::solve(black_box(problem), &options).unwrap());
                }
            })
        });
    }
    group.finish();
}

fn ces_and_rhoca(c: &mut Criterion) {
    let problems = instances(20, 7);
    let mut group = c.benchmark_group("7 robots 20 nodes");
    group.throughput(Throughput::Elements(INSTANCES));
    group.bench_function("ces cold", |b| {
        b.iter(|| {
            for problem in &problems {
                black_box(tcgre::ces::solve(black_box(problem)).unwrap());
            }
        })
    });
    group.bench_function("rhoca cold", |b| {
        b.iter(|| {
            for problem in &problems {
                black_box(tcgre::rhoca::solve(black_box(problem), HORIZON).unwrap());
            }
        })
    });
    // Warm: one cache per graph, already holding every table, as in Alg. 2's loop over
    // sub-goal combinations.
    let warm = || {
        problems
            .iter()
            .map(|p| {
                let mut cache = DistanceCache::new();
                tcgre::rhoca::solve_with(p, HORIZON, &mut cache).unwrap();
                tcgre::ces::solve_with(p, &mut cache).unwrap();
                cache
            })
            .collect::<Vec<_>>()
    };
    let mut caches = warm();
    group.bench_function("ces warm", |b| {
        b.iter(|| {
            for (problem, cache) in problems.iter().zip(caches.iter_mut()) {
                black_box(tcgre::ces::solve_with(black_box(problem), cache).unwrap());
            }
        })
    });
    group.bench_function("rhoca warm", |b| {
        b.iter(|| {
            for (problem, cache) in problems.iter().zip(caches.iter_mut()) {
                black_box(tcgre::rhoca::solve_with(black_box(problem), HORIZON, cache).unwrap());
            }
        })
    });
    group.finish();
}

criterion_group!(benches, jsg, ces_and_rhoca);
criterion_main!(benches);
