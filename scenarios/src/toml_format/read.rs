//! Reading the TOML scenario format: toml's spanned document tree walked by hand, every value
//! recorded where it was read, so that errors (here and the validator's) name the line.

use std::collections::BTreeMap;
use std::ops::Range;

use toml::de::{DeArray, DeTable, DeValue};
use toml::Spanned;

use super::{
    default_robot_type, name_from_origin, EDGE_FIELDS, FORMAT_VERSION, PARAM_FIELDS, RADIO_DELAY, ROBOT_FIELDS,
    ROOT_FIELDS, TYPE_FIELDS,
};
use crate::error::{InvalidKind, LineIndex, ScenarioError};
use crate::model::{EdgeSpec, LossModel, Point, RobotSpec, RobotType, RunParams, Scenario};
use crate::validate::{parent_path, validate_located, Locator};

/// Parses and validates a TOML scenario. `origin` names the text in error messages (usually
/// the file path).
pub fn parse_toml(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
    let lines = LineIndex::new(text);
    let root = DeTable::parse(text).map_err(|error| {
        let (line, column) = match error.span() {
            Some(span) => {
                let (line, column) = lines.line_column(text, span.start);
                (Some(line), Some(column))
            }
            None => (None, None),
        };
        ScenarioError::Syntax {
            origin: origin.to_string(),
            line,
            column,
            message: format!("TOML syntax error: {}", error.message().trim_end()),
        }
    })?;
    let mut reader = Reader { origin, lines, offsets: BTreeMap::new() };
    let scenario = reader.scenario(root.get_ref())?;
    validate_located(&scenario, origin, &reader)?;
    Ok(scenario)
}

type Value<'i> = Spanned<DeValue<'i>>;

struct Reader<'a> {
    origin: &'a str,
    lines: LineIndex,
    /// Where each field path was read: the byte offset of its value.
    offsets: BTreeMap<String, usize>,
}

impl Locator for Reader<'_> {
    fn locate(&self, path: &str) -> (String, Option<usize>) {
        let mut probe = Some(path);
        while let Some(candidate) = probe {
            if let Some(&offset) = self.offsets.get(candidate) {
                return (path.to_string(), Some(self.lines.line(offset)));
            }
            probe = parent_path(candidate);
        }
        (path.to_string(), None)
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn describe(value: &DeValue<'_>) -> String {
    match value {
        DeValue::String(s) => format!("string {s:?}"),
        DeValue::Integer(i) => format!("integer {i}"),
        DeValue::Float(f) => format!("float {f}"),
        DeValue::Boolean(b) => format!("boolean {b}"),
        DeValue::Datetime(d) => format!("datetime {d}"),
        DeValue::Array(_) => "an array".to_string(),
        DeValue::Table(_) => "a table".to_string(),
    }
}

impl Reader<'_> {
    fn error_at(&self, path: &str, offset: Option<usize>, kind: InvalidKind) -> ScenarioError {
        let line = match offset {
            Some(offset) => Some(self.lines.line(offset)),
            None => self.locate(path).1,
        };
        ScenarioError::Invalid { origin: self.origin.to_string(), line, field: path.to_string(), kind }
    }

    fn record(&mut self, path: &str, span: Range<usize>) {
        self.offsets.entry(path.to_string()).or_insert(span.start);
    }

    fn wrong_type(&self, value: &Value<'_>, path: &str, expected: &'static str) -> ScenarioError {
        self.error_at(
            path,
            Some(value.span().start),
            InvalidKind::WrongType { expected, found: describe(value.get_ref()) },
        )
    }

    /// Rejects keys outside `allowed`: a misspelt key must not silently do nothing.
    fn check_fields(&self, table: &DeTable<'_>, path: &str, allowed: &[&str]) -> Result<(), ScenarioError> {
        for (key, _) in table.iter() {
            if !allowed.contains(&key.get_ref().as_ref()) {
                return Err(self.error_at(
                    &join(path, key.get_ref()),
                    Some(key.span().start),
                    InvalidKind::UnknownField { expected: allowed.join(", ") },
                ));
            }
        }
        Ok(())
    }

    fn missing(&self, path: &str, hint: &str) -> ScenarioError {
        self.error_at(path, None, InvalidKind::Missing { hint: hint.to_string() })
    }

    fn table<'v, 'i>(&mut self, value: &'v Value<'i>, path: &str) -> Result<&'v DeTable<'i>, ScenarioError> {
        self.record(path, value.span());
        match value.get_ref() {
            DeValue::Table(table) => Ok(table),
            _ => Err(self.wrong_type(value, path, "a table")),
        }
    }

    fn array<'v, 'i>(&mut self, value: &'v Value<'i>, path: &str) -> Result<&'v DeArray<'i>, ScenarioError> {
        self.record(path, value.span());
        match value.get_ref() {
            DeValue::Array(array) => Ok(array),
            _ => Err(self.wrong_type(value, path, "an array")),
        }
    }

    fn integer(&mut self, value: &Value<'_>, path: &str, expected: &'static str) -> Result<i128, ScenarioError> {
        self.record(path, value.span());
        match value.get_ref() {
            DeValue::Integer(integer) => {
                let digits: String = integer.as_str().chars().filter(|&c| c != '_').collect();
                i128::from_str_radix(&digits, integer.radix()).map_err(|_| self.wrong_type(value, path, expected))
            }
            _ => Err(self.wrong_type(value, path, expected)),
        }
    }

    fn unsigned<T: TryFrom<i128>>(
        &mut self,
        value: &Value<'_>,
        path: &str,
        expected: &'static str,
    ) -> Result<T, ScenarioError> {
        let integer = self.integer(value, path, expected)?;
        T::try_from(integer).map_err(|_| {
            self.error_at(
                path,
                Some(value.span().start),
                InvalidKind::WrongType { expected, found: format!("integer {integer}") },
            )
        })
    }

    fn node_id(&mut self, value: &Value<'_>, path: &str) -> Result<usize, ScenarioError> {
        self.unsigned(value, path, "a node id (an integer >= 0)")
    }

    /// A number: TOML floats, and integers for convenience (`side = 1`). Non-finite floats are
    /// passed on so that the validator reports them as such.
    fn number(&mut self, value: &Value<'_>, path: &str) -> Result<f64, ScenarioError> {
        self.record(path, value.span());
        match value.get_ref() {
            DeValue::Float(float) => {
                let text: String = float.as_str().chars().filter(|&c| c != '_').collect();
                let negative = text.starts_with('-');
                if text.contains("nan") {
                    Ok(f64::NAN)
                } else if text.contains("inf") {
                    Ok(if negative { f64::NEG_INFINITY } else { f64::INFINITY })
                } else {
                    text.parse::<f64>().map_err(|_| self.wrong_type(value, path, "a number"))
                }
            }
            DeValue::Integer(_) => Ok(self.integer(value, path, "a number")? as f64),
            _ => Err(self.wrong_type(value, path, "a number")),
        }
    }

    fn boolean(&mut self, value: &Value<'_>, path: &str) -> Result<bool, ScenarioError> {
        self.record(path, value.span());
        match value.get_ref() {
            DeValue::Boolean(b) => Ok(*b),
            _ => Err(self.wrong_type(value, path, "true or false")),
        }
    }

    fn string(&mut self, value: &Value<'_>, path: &str) -> Result<String, ScenarioError> {
        self.record(path, value.span());
        match value.get_ref() {
            DeValue::String(s) => Ok(s.to_string()),
            _ => Err(self.wrong_type(value, path, "a string")),
        }
    }

    fn numbers(&mut self, value: &Value<'_>, path: &str) -> Result<Vec<f64>, ScenarioError> {
        let array = self.array(value, path)?;
        array.iter().enumerate().map(|(i, item)| self.number(item, &format!("{path}[{i}]"))).collect()
    }

    fn scenario(&mut self, root: &DeTable<'_>) -> Result<Scenario, ScenarioError> {
        self.check_fields(root, "", ROOT_FIELDS)?;
        if let Some(value) = root.get("format") {
            let found = self.integer(value, "format", "an integer")?;
            if found != i128::from(FORMAT_VERSION) {
                return Err(self.error_at(
                    "format",
                    Some(value.span().start),
                    InvalidKind::UnsupportedFormat {
                        found: i64::try_from(found).unwrap_or(i64::MAX),
                        supported: FORMAT_VERSION,
                    },
                ));
            }
        }
        let name = match root.get("name") {
            Some(value) => self.string(value, "name")?,
            None => name_from_origin(self.origin),
        };
        let side = match root.get("side") {
            Some(value) => self.number(value, "side")?,
            None => 1.0,
        };

        let coordinates = match root.get("nodes") {
            Some(value) => Some(self.nodes(value)?),
            None => None,
        };
        let declared = match root.get("n_nodes") {
            Some(value) => Some(self.unsigned::<usize>(value, "n_nodes", "a node count (an integer >= 0)")?),
            None => None,
        };
        let n_nodes = match (&coordinates, declared) {
            (Some(points), Some(n_nodes)) if n_nodes != points.len() => {
                return Err(self.error_at(
                    "n_nodes",
                    None,
                    InvalidKind::NodeCountMismatch { n_nodes, n_coordinates: points.len() },
                ));
            }
            (Some(points), _) => points.len(),
            (None, Some(n_nodes)) => n_nodes,
            (None, None) => {
                return Err(self
                    .missing("nodes", " (give nodes = [[x, y], ...], or n_nodes = N for a graph without coordinates)"))
            }
        };

        let file_ids = match root.get("file_ids") {
            Some(value) => {
                let array = self.array(value, "file_ids")?;
                let mut ids = Vec::with_capacity(array.len());
                for (node, item) in array.iter().enumerate() {
                    ids.push(self.string(item, &format!("file_ids[{node}]"))?);
                }
                self.one_per_node(value, "file_ids", ids.len(), n_nodes)?;
                Some(ids)
            }
            None => None,
        };
        let lonlat = match root.get("lonlat") {
            Some(value) => {
                let points = self.points(value, "lonlat", "a node's longitude and latitude are [lon, lat]")?;
                self.one_per_node(value, "lonlat", points.len(), n_nodes)?;
                Some(points)
            }
            None => None,
        };

        let types = match root.get("types") {
            Some(value) => self.types(value)?,
            None => vec![default_robot_type(1)],
        };
        let edges = match root.get("edges") {
            Some(value) => {
                let array = self.array(value, "edges")?;
                let mut edges = Vec::with_capacity(array.len());
                for (edge_idx, item) in array.iter().enumerate() {
                    edges.push(self.edge(item, &format!("edges[{edge_idx}]"))?);
                }
                edges
            }
            None => Vec::new(),
        };
        let robots = match root.get("robots") {
            Some(value) => {
                let array = self.array(value, "robots")?;
                let mut robots = Vec::with_capacity(array.len());
                for (robot_idx, item) in array.iter().enumerate() {
                    robots.push(self.robot(item, &format!("robots[{robot_idx}]"))?);
                }
                robots
            }
            None => Vec::new(),
        };
        let params = match root.get("params") {
            Some(value) => self.params(value)?,
            None => RunParams::default(),
        };
        Ok(Scenario { name, side, n_nodes, coordinates, file_ids, lonlat, edges, types, robots, params })
    }

    /// A per-node list (`file_ids`, `lonlat`) must have one entry per node.
    fn one_per_node(&self, value: &Value<'_>, path: &str, found: usize, n_nodes: usize) -> Result<(), ScenarioError> {
        if found == n_nodes {
            return Ok(());
        }
        Err(self.error_at(
            path,
            Some(value.span().start),
            InvalidKind::WrongLength { found, expected: n_nodes, what: "one per node" },
        ))
    }

    fn nodes(&mut self, value: &Value<'_>) -> Result<Vec<Point>, ScenarioError> {
        self.points(value, "nodes", "a node is [x, y]")
    }

    /// A list of `[a, b]` pairs under `field`.
    fn points(&mut self, value: &Value<'_>, field: &str, what: &'static str) -> Result<Vec<Point>, ScenarioError> {
        let array = self.array(value, field)?;
        let mut points = Vec::with_capacity(array.len());
        for (node, item) in array.iter().enumerate() {
            let path = format!("{field}[{node}]");
            let pair = self.array(item, &path)?;
            if pair.len() != 2 {
                return Err(self.error_at(
                    &path,
                    Some(item.span().start),
                    InvalidKind::WrongLength { found: pair.len(), expected: 2, what },
                ));
            }
            let x = self.number(&pair[0], &format!("{path}[0]"))?;
            let y = self.number(&pair[1], &format!("{path}[1]"))?;
            points.push(Point { x, y });
        }
        Ok(points)
    }

    fn types(&mut self, value: &Value<'_>) -> Result<Vec<RobotType>, ScenarioError> {
        let array = self.array(value, "types")?;
        let n_types = array.len();
        let mut types = Vec::with_capacity(n_types);
        for (h, item) in array.iter().enumerate() {
            let path = format!("types[{h}]");
            let table = self.table(item, &path)?;
            self.check_fields(table, &path, TYPE_FIELDS)?;
            let mut robot_type = default_robot_type(n_types);
            robot_type.name = format!("type{h}");
            if let Some(v) = table.get("name") {
                robot_type.name = self.string(v, &format!("{path}.name"))?;
            }
            for (key, slot) in [
                ("kappa", &mut robot_type.kappa),
                ("rho", &mut robot_type.rho),
                ("sigma", &mut robot_type.sigma),
                ("tau", &mut robot_type.tau),
                ("gamma", &mut robot_type.gamma),
            ] {
                if let Some(v) = table.get(key) {
                    *slot = self.number(v, &format!("{path}.{key}"))?;
                }
            }
            if let Some(v) = table.get("beta") {
                let beta_path = format!("{path}.beta");
                // One number is shorthand for the same beta with every supporter type.
                robot_type.beta = match v.get_ref() {
                    DeValue::Integer(_) | DeValue::Float(_) => {
                        vec![self.number(v, &beta_path)?; n_types]
                    }
                    _ => self.numbers(v, &beta_path)?,
                };
            }
            types.push(robot_type);
        }
        Ok(types)
    }

    fn edge(&mut self, value: &Value<'_>, path: &str) -> Result<EdgeSpec, ScenarioError> {
        let table = self.table(value, path)?;
        self.check_fields(table, path, EDGE_FIELDS)?;
        let u_path = format!("{path}.u");
        let u = match table.get("u") {
            Some(v) => self.node_id(v, &u_path)?,
            None => return Err(self.missing(&u_path, "")),
        };
        let v_path = format!("{path}.v");
        let v = match table.get("v") {
            Some(value) => self.node_id(value, &v_path)?,
            None => return Err(self.missing(&v_path, "")),
        };
        let support = match table.get("support") {
            Some(value) => {
                let support_path = format!("{path}.support");
                let array = self.array(value, &support_path)?;
                let mut support = Vec::with_capacity(array.len());
                for (j, item) in array.iter().enumerate() {
                    support.push(self.node_id(item, &format!("{support_path}[{j}]"))?);
                }
                support
            }
            None => Vec::new(),
        };
        let cost = match table.get("cost") {
            Some(value) => Some(self.numbers(value, &format!("{path}.cost"))?),
            None => None,
        };
        let c_hat = match table.get("c_hat") {
            Some(value) => {
                let c_hat_path = format!("{path}.c_hat");
                let rows = self.array(value, &c_hat_path)?;
                let mut matrix = Vec::with_capacity(rows.len());
                for (receiver, row) in rows.iter().enumerate() {
                    matrix.push(self.numbers(row, &format!("{c_hat_path}[{receiver}]"))?);
                }
                Some(matrix)
            }
            None => None,
        };
        let length = match table.get("length") {
            Some(value) => Some(self.number(value, &format!("{path}.length"))?),
            None => None,
        };
        Ok(EdgeSpec { u, v, support, cost, c_hat, length })
    }

    fn robot(&mut self, value: &Value<'_>, path: &str) -> Result<RobotSpec, ScenarioError> {
        let table = self.table(value, path)?;
        self.check_fields(table, path, ROBOT_FIELDS)?;
        let robot_type = match table.get("type") {
            Some(v) => self.unsigned(v, &format!("{path}.type"), "a type index (an integer >= 0)")?,
            None => 0,
        };
        let mut node = |key: &str| -> Result<usize, ScenarioError> {
            let node_path = format!("{path}.{key}");
            match table.get(key) {
                Some(v) => self.node_id(v, &node_path),
                None => Err(self.missing(&node_path, "")),
            }
        };
        let start = node("start")?;
        let goal = node("goal")?;
        Ok(RobotSpec { robot_type, start, goal })
    }

    fn params(&mut self, value: &Value<'_>) -> Result<RunParams, ScenarioError> {
        let table = self.table(value, "params")?;
        self.check_fields(table, "params", PARAM_FIELDS)?;
        let mut params = RunParams::default();
        for (key, slot) in [
            ("sensing_factor", &mut params.sensing_factor),
            ("comm_factor", &mut params.comm_factor),
            ("alpha", &mut params.alpha),
            ("epsilon", &mut params.epsilon),
            ("loss_probability", &mut params.loss_probability),
        ] {
            if let Some(v) = table.get(key) {
                *slot = self.number(v, &format!("params.{key}"))?;
            }
        }
        if let Some(v) = table.get("step_limit") {
            params.step_limit =
                Some(self.unsigned(v, "params.step_limit", "a step count (an integer from 0 to 4294967295)")?);
        }
        if let Some(v) = table.get("candidate_cap") {
            params.candidate_cap = self.unsigned(v, "params.candidate_cap", "an integer >= 1")?;
        }
        if let Some(v) = table.get("horizon") {
            params.horizon = self.unsigned(v, "params.horizon", "an integer >= 1")?;
        }
        if let Some(v) = table.get("finished_robots_support") {
            params.finished_robots_support = self.boolean(v, "params.finished_robots_support")?;
        }
        if let Some(v) = table.get("loss_model") {
            let name = self.string(v, "params.loss_model")?;
            params.loss_model = LossModel::from_name(&name).ok_or_else(|| {
                self.error_at(
                    "params.loss_model",
                    Some(v.span().start),
                    InvalidKind::UnknownName { found: name.clone(), expected: LossModel::names() },
                )
            })?;
        }
        if let Some(v) = table.get("radio_budget_bytes") {
            params.radio_budget_bytes =
                self.unsigned(v, "params.radio_budget_bytes", "a byte count (an integer >= 0; 0 is unlimited)")?;
        }
        if let Some(v) = table.get("radio_delay_steps") {
            params.radio_delay_steps = self.unsigned(v, "params.radio_delay_steps", RADIO_DELAY)?;
        }
        if let Some(v) = table.get("seed") {
            const SEED: &str = "a seed (an integer from 0 to 2^64 - 1, or such a number in a string)";
            // TOML integers are i64, so seeds above i64::MAX are written as strings.
            params.seed = match v.get_ref() {
                DeValue::String(_) => {
                    let text = self.string(v, "params.seed")?;
                    text.trim().parse::<u64>().map_err(|_| self.wrong_type(v, "params.seed", SEED))?
                }
                _ => self.unsigned(v, "params.seed", SEED)?,
            };
        }
        Ok(params)
    }
}
