//! NRL's properties file (`*.d`, nrl-notes section 3.2): `key=value` lines, keys trimmed and
//! lower-cased, `#` comments, lists comma-separated. Stricter than NRL: a malformed number, a
//! boolean other than `true`/`false`, a repeated key or an inconsistent list is an error naming
//! the line, where NRL drops or misreads it silently; unknown keys are kept in
//! [`NrlProps::unknown`] (NRL ignores them).

use super::NrlError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// NRL's robots (`src/robot`): each has a fixed joint table in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NrlRobot {
    /// `Torobo.h`: 16 joints (two 6-joint arms, torso 2, head 2).
    Torobo,
    /// `Cartesian.h`: 3 joints, +-50 deg.
    Cartesian,
    /// `Generic.h`: 28 joints (four copies of the arm block, then Torobo's last four).
    Generic,
}

/// NRL's arm block (degrees), shared by its Torobo and Generic tables.
const ARM_DEG: [(f64, f64); 6] = [
    (-65.0, 245.0),
    (-40.0, 100.0),
    (-155.0, 155.0),
    (-45.0, 110.0),
    (-155.0, 155.0),
    (-100.0, 100.0),
];
/// NRL's last four Torobo joints (torso, head), degrees.
const TORSO_HEAD_DEG: [(f64, f64); 4] =
    [(-75.0, 75.0), (-20.0, 50.0), (-85.0, 85.0), (-40.0, 40.0)];

impl NrlRobot {
    /// The `robot` value.
    pub fn name(self) -> &'static str {
        match self {
            NrlRobot::Torobo => "torobo",
            NrlRobot::Cartesian => "cartesian",
            NrlRobot::Generic => "generic",
        }
    }

    /// Parses a `robot` value.
    pub fn from_name(s: &str) -> Option<Self> {
        [NrlRobot::Torobo, NrlRobot::Cartesian, NrlRobot::Generic]
            .into_iter()
            .find(|r| r.name() == s)
    }

    /// The robot's joint limits in degrees, all joints in NRL's index order (nrl-notes 1.10).
    pub fn limits_deg(self) -> Vec<(f64, f64)> {
        match self {
            NrlRobot::Cartesian => vec![(-50.0, 50.0); 3],
            NrlRobot::Torobo => [&ARM_DEG[..], &ARM_DEG[..], &TORSO_HEAD_DEG[..]].concat(),
            NrlRobot::Generic => [
                &ARM_DEG[..],
                &ARM_DEG[..],
                &ARM_DEG[..],
                &ARM_DEG[..],
                &TORSO_HEAD_DEG[..],
            ]
            .concat(),
        }
    }

    /// Number of joints the `activejoints` list must flag.
    pub fn full_dof(self) -> usize {
        self.limits_deg().len()
    }
}

/// A parsed NRL properties file of a `pvrnn` network.
#[derive(Clone, Debug, PartialEq)]
pub struct NrlProps {
    /// `datapath`: the data-set directory, verbatim.
    pub datapath: String,
    /// `modelpath`: the model directory, verbatim.
    pub modelpath: String,
    /// `robot`.
    pub robot: NrlRobot,
    /// `activejoints`: one flag per robot joint.
    pub activejoints: Vec<bool>,
    /// `nsamples`: samples of each primitive.
    pub nsamples: Vec<usize>,
    /// `d`, deterministic units per layer, bottom (L0) first.
    pub d: Vec<usize>,
    /// `z`, stochastic units per layer.
    pub z: Vec<usize>,
    /// `t`, time constants per layer (whole numbers: NRL reads them as `int`).
    pub t: Vec<f64>,
    /// `w`, meta-priors per layer.
    pub w: Vec<f64>,
    /// `epochs`.
    pub epochs: u64,
    /// `alpha`, `beta1`, `beta2` of Adam.
    pub adam: [f64; 3],
    /// `shuffle`, `retrain`, `greedy`.
    pub flags: [bool; 3],
    /// `dsoft`, degrees.
    pub dsoft: f64,
    /// `sigma`, normalised units.
    pub sigma: f64,
    /// Keys NRL does not know (ignored by NRL), with their lines.
    pub unknown: Vec<(usize, String)>,
}

/// The required keys, in the order [`NrlProps::to_text`] writes them.
const REQUIRED: [&str; 19] = [
    "datapath",
    "modelpath",
    "network",
    "robot",
    "activejoints",
    "nsamples",
    "w",
    "d",
    "z",
    "t",
    "epochs",
    "alpha",
    "beta1",
    "beta2",
    "shuffle",
    "retrain",
    "greedy",
    "dsoft",
    "sigma",
];
/// Keys NRL knows that are not required for `pvrnn`.
const OPTIONAL: [&str; 1] = ["w1"];

/// The raw `key -> (line, value)` map of a properties file.
struct Raw {
    path: PathBuf,
    map: HashMap<String, (usize, String)>,
}

impl Raw {
    fn err(&self, key: &str, why: impl Into<String>) -> NrlError {
        NrlError::Property {
            path: self.path.clone(),
            line: self.map.get(key).map_or(0, |v| v.0),
            key: key.into(),
            why: why.into(),
        }
    }

    fn get(&self, key: &'static str) -> Result<&str, NrlError> {
        match self.map.get(key) {
            Some((_, v)) => Ok(v.as_str()),
            None => Err(NrlError::MissingKey {
                path: self.path.clone(),
                key,
            }),
        }
    }

    fn floats(&self, key: &'static str) -> Result<Vec<f64>, NrlError> {
        let v = self.get(key)?;
        v.split(',')
            .map(|tok| {
                let t = tok.trim();
                t.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| self.err(key, format!("'{t}' is not a finite number")))
            })
            .collect()
    }

    fn float(&self, key: &'static str) -> Result<f64, NrlError> {
        let v = self.floats(key)?;
        match v.as_slice() {
            [x] => Ok(*x),
            _ => Err(self.err(key, format!("one value expected, found {}", v.len()))),
        }
    }

    fn ints(&self, key: &'static str) -> Result<Vec<usize>, NrlError> {
        self.floats(key)?
            .into_iter()
            .map(|x| {
                if x >= 0.0 && x.fract() == 0.0 && x <= 1e9 {
                    Ok(x as usize)
                } else {
                    Err(self.err(
                        key,
                        format!("{x} is not a whole number (NRL would truncate it)"),
                    ))
                }
            })
            .collect()
    }

    fn boolean(&self, key: &'static str) -> Result<bool, NrlError> {
        match self.get(key)? {
            "true" => Ok(true),
            "false" => Ok(false),
            v => Err(self.err(
                key,
                format!(
                    "'{v}' is neither `true` nor `false` (NRL reads anything but `true` as false)"
                ),
            )),
        }
    }
}

impl NrlProps {
    /// Reads and checks the properties file `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, NrlError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(NrlError::io(path))?;
        Self::parse(&text, path)
    }

    /// Parses properties text; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, NrlError> {
        let mut raw = Raw {
            path: path.to_path_buf(),
            map: HashMap::new(),
        };
        let mut unknown = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let n = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let (key, value) = line.split_once('=').unwrap_or((line, ""));
            let key = key.trim().to_lowercase();
            if key.starts_with('#') {
                continue;
            }
            let bad = |why: &str| NrlError::Property {
                path: path.to_path_buf(),
                line: n,
                key: key.clone(),
                why: why.into(),
            };
            if key.is_empty() {
                return Err(bad("empty key"));
            }
            if !line.contains('=') {
                return Err(bad("no '=' on the line (expected key=value)"));
            }
            if !REQUIRED.contains(&key.as_str()) && !OPTIONAL.contains(&key.as_str()) {
                unknown.push((n, key));
                continue;
            }
            if let Some((first, _)) = raw.map.get(&key) {
                return Err(bad(&format!("given twice (first on line {first})")));
            }
            raw.map.insert(key, (n, value.trim().to_owned()));
        }
        for key in REQUIRED {
            raw.get(key)?;
        }
        let network = raw.get("network")?;
        if network != "pvrnn" {
            let why = match network {
                "pvrnnbeta" => {
                    "NRL's `pvrnnbeta` (top-down only, no bottom-up path, a fixed N(0,I) \
                                first prior, `w1`) has no counterpart in the project; the project \
                                models NRL's `pvrnn`"
                        .to_owned()
                }
                other => format!("unknown network '{other}' (NRL knows pvrnn and pvrnnbeta)"),
            };
            return Err(NrlError::Unsupported {
                path: path.to_path_buf(),
                key: "network".into(),
                value: network.into(),
                why,
            });
        }
        let robot_name = raw.get("robot")?;
        let robot = NrlRobot::from_name(robot_name).ok_or_else(|| NrlError::Unsupported {
            path: path.to_path_buf(),
            key: "robot".into(),
            value: robot_name.into(),
            why: "NRL's robots are torobo, cartesian and generic; no joint table for another"
                .into(),
        })?;
        let activejoints = raw
            .ints("activejoints")?
            .into_iter()
            .map(|f| match f {
                0 => Ok(false),
                1 => Ok(true),
                x => Err(raw.err("activejoints", format!("flag {x} is neither 0 nor 1"))),
            })
            .collect::<Result<Vec<_>, _>>()?;
        if activejoints.len() != robot.full_dof() {
            return Err(raw.err(
                "activejoints",
                format!(
                    "{} flags, the {} robot has {} joints",
                    activejoints.len(),
                    robot.name(),
                    robot.full_dof()
                ),
            ));
        }
        if !activejoints.contains(&true) {
            return Err(raw.err("activejoints", "no joint is active"));
        }
        let nsamples = raw.ints("nsamples")?;
        if nsamples.contains(&0) {
            return Err(raw.err("nsamples", "every primitive needs at least one sample"));
        }
        let (d, z, t, w) = (
            raw.ints("d")?,
            raw.ints("z")?,
            raw.ints("t")?
                .into_iter()
                .map(|t| t as f64)
                .collect::<Vec<_>>(),
            raw.floats("w")?,
        );
        for (key, len) in [("z", z.len()), ("t", t.len()), ("w", w.len())] {
            if len != d.len() {
                return Err(raw.err(key, format!("{len} values, `d` gives {} layers", d.len())));
            }
        }
        let epochs = raw.ints("epochs")?;
        let epochs = match epochs.as_slice() {
            [e] => *e as u64,
            _ => return Err(raw.err("epochs", "one value expected")),
        };
        let props = Self {
            datapath: raw.get("datapath")?.into(),
            modelpath: raw.get("modelpath")?.into(),
            robot,
            activejoints,
            nsamples,
            d,
            z,
            t,
            w,
            epochs,
            adam: [
                raw.float("alpha")?,
                raw.float("beta1")?,
                raw.float("beta2")?,
            ],
            flags: [
                raw.boolean("shuffle")?,
                raw.boolean("retrain")?,
                raw.boolean("greedy")?,
            ],
            dsoft: raw.float("dsoft")?,
            sigma: raw.float("sigma")?,
            unknown,
        };
        for (key, v) in [("dsoft", props.dsoft), ("sigma", props.sigma)] {
            if v <= 0.0 {
                return Err(raw.err(key, format!("{v} must be > 0")));
            }
        }
        if let Err(e) = super::network_config(&props).validate() {
            let key = match e.key.split('.').next_back() {
                Some("tau") => "t",
                Some(k) if ["d", "z", "w"].contains(&k) => k,
                _ => "d",
            };
            return Err(raw.err(key, e.to_string()));
        }
        Ok(props)
    }

    /// Indices of the active joints, NRL's column order of the data set and output layer.
    pub fn active_indices(&self) -> Vec<usize> {
        (0..self.activejoints.len())
            .filter(|&j| self.activejoints[j])
            .collect()
    }

    /// The properties as NRL's text (keys in the shipped files' order, shortest round-trip
    /// numbers).
    pub fn to_text(&self) -> String {
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let ints = |v: &[usize]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let flags: Vec<usize> = self.activejoints.iter().map(|&a| a as usize).collect();
        let mut s = String::new();
        let values = [
            self.datapath.clone(),
            self.modelpath.clone(),
            "pvrnn".into(),
            self.robot.name().into(),
            ints(&flags),
            ints(&self.nsamples),
            list(&self.w),
            ints(&self.d),
            ints(&self.z),
            list(&self.t),
            self.epochs.to_string(),
            self.adam[0].to_string(),
            self.adam[1].to_string(),
            self.adam[2].to_string(),
            self.flags[0].to_string(),
            self.flags[1].to_string(),
            self.flags[2].to_string(),
            self.dsoft.to_string(),
            self.sigma.to_string(),
        ];
        for (k, v) in REQUIRED.iter().zip(values) {
            s.push_str(&format!("{k}={v}\n"));
        }
        s
    }
}
