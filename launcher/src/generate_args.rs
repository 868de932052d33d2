//! The flags of `hpr generate`: one for every number of the generator and the run parameters.

use scenarios::generate::GeneratorConfig;
use scenarios::LossModel;

#[derive(clap::Args, Clone, Debug)]
pub struct GeneratorArgs {
    /// Number of nodes, placed uniformly in the square.
    #[arg(long, default_value_t = 20)]
    pub nodes: usize,
    /// Probability that a node pair is an edge (the graph is redrawn until connected).
    #[arg(long, default_value_t = 0.5)]
    pub edge_prob: f64,
    /// Fraction of edges that are risky.
    #[arg(long, default_value_t = 0.2)]
    pub risky: f64,
    /// Number of robots (distinct starts, distinct goals).
    #[arg(long, default_value_t = 7)]
    pub robots: usize,
    /// Number of robot types (1-3: ground, aerial, legged).
    #[arg(long, default_value_t = 2)]
    pub types: usize,
    /// Seed of the graph and the robots.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Side L of the square.
    #[arg(long, default_value_t = 1.0)]
    pub side: f64,
    /// Scenario name (default: made from the numbers).
    #[arg(long)]
    pub name: Option<String>,
    /// Sensing factor f_s.
    #[arg(long, default_value_t = 0.25)]
    pub sensing_factor: f64,
    /// Communication factor f_c.
    #[arg(long, default_value_t = 0.5)]
    pub comm_factor: f64,
    /// Step limit T (default 5 |V|).
    #[arg(long)]
    pub step_limit: Option<u32>,
    /// Weight alpha of C3.
    #[arg(long, default_value_t = 1.0)]
    pub alpha: f64,
    /// Candidate cap k per robot in Alg. 2.
    #[arg(long, default_value_t = 3)]
    pub candidate_cap: usize,
    /// Epsilon of the epsilon-greedy variant.
    #[arg(long, default_value_t = 0.8)]
    pub epsilon: f64,
    /// Seed of the run's random streams (default: --seed).
    #[arg(long)]
    pub run_seed: Option<u64>,
    /// Robots at their goal stay available as supporters.
    #[arg(long)]
    pub finished_robots_support: bool,
    /// Per-message loss probability.
    #[arg(long, default_value_t = 0.0)]
    pub loss: f64,
    /// RHOC-A* horizon H.
    #[arg(long, default_value_t = 3)]
    pub horizon: usize,
    /// How loss depends on distance: uniform, or distance (none up to half the range, rising
    /// linearly to --loss at the range).
    #[arg(long, default_value = "uniform", value_parser = loss_model)]
    pub loss_model: LossModel,
    /// Wire bytes each robot may transmit per step (0: unlimited).
    #[arg(long, default_value_t = 0)]
    pub radio_budget_bytes: u64,
    /// Whole steps between a transmission and its delivery.
    #[arg(long, default_value_t = 0)]
    pub radio_delay_steps: u32,
}

fn loss_model(name: &str) -> Result<LossModel, String> {
    LossModel::from_name(name).ok_or_else(|| format!("unknown loss model {name:?} (known: {})", LossModel::names()))
}

impl GeneratorArgs {
    /// The generator configuration (checked by the generator itself).
    pub fn to_config(&self) -> GeneratorConfig {
        let mut config = GeneratorConfig {
            name: self.name.clone(),
            n_nodes: self.nodes,
            edge_prob: self.edge_prob,
            risky_fraction: self.risky,
            n_robots: self.robots,
            n_types: self.types,
            seed: self.seed,
            side: self.side,
            ..GeneratorConfig::default()
        };
        let p = &mut config.params;
        p.sensing_factor = self.sensing_factor;
        p.comm_factor = self.comm_factor;
        p.step_limit = self.step_limit;
        p.alpha = self.alpha;
        p.candidate_cap = self.candidate_cap;
        p.epsilon = self.epsilon;
        p.seed = self.run_seed.unwrap_or(self.seed);
        p.finished_robots_support = self.finished_robots_support;
        p.loss_probability = self.loss;
        p.horizon = self.horizon;
        p.loss_model = self.loss_model;
        p.radio_budget_bytes = self.radio_budget_bytes;
        p.radio_delay_steps = self.radio_delay_steps;
        config
    }
}
