//! Demonstrations from the robot's own recordings (issue 22, section 4; `docs/robots.md`,
//! "Importing demonstrations"): a `sensor_msgs/msg/JointState` stream of an MCAP recording
//! (rosbag2's or the project's) or a CSV with a time column becomes a data set in the format
//! of [`crate::data::dataset`], plus a `manifest.json` with its provenance.
//!
//! - [`mcap`], [`csv`]: read the samples, per joint by name ([`track`]);
//! - [`segment`]: cut the recording into primitives (time ranges or markers);
//! - [`resample`]: resample each segment to the network rate (spec section 6: 4 Hz) by linear
//!   interpolation between the two neighbouring samples, refusing gaps longer than the limit;
//! - [`manifest`]: the provenance.
//!
//! Angles outside the robot description's limits (the softmax code's, spec section 2) are an
//! error, or clamped with [`ImportConfig::clamp`]. Every problem is an [`ImportError`] naming
//! the file and the place; nothing is written unless the whole import succeeds.

pub mod csv;
pub mod manifest;
pub mod mcap;
pub mod resample;
pub mod segment;
pub mod track;

use std::path::{Path, PathBuf};

use hri_common::JointSpec;
use torobo_model::RobotDescription;

use crate::data::dataset::{
    write_dataset, Dataset, Manifest, Provenance, Sequence, SequenceEntry, MANIFEST_FILE, MIN_STEPS,
};
use crate::error::Error;
pub use crate::error::ImportError;
pub use manifest::{ImportManifest, MANIFEST_JSON};
pub use mcap::TimeBase;
pub use segment::{Segment, Segmentation};
use track::Track;

/// The generator named in the data set's `manifest.toml`.
pub const GENERATOR: &str = "experiment::jobs::import";

/// The topic read by default.
pub const DEFAULT_TOPIC: &str = "/joint_states";

/// The default `max_gap_s` in network periods.
pub const DEFAULT_MAX_GAP_PERIODS: f64 = 2.0;

/// What to import and how.
#[derive(Clone, Debug)]
pub struct ImportConfig {
    /// The recording: an `.mcap` file, a rosbag2 folder holding one, or a `.csv` file.
    pub input: PathBuf,
    /// The data-set directory to write.
    pub out: PathBuf,
    /// The data set's name (default: the output directory's name).
    pub name: Option<String>,
    /// The JointState topic (MCAP).
    pub topic: String,
    /// Which time of a message is its sample time (MCAP).
    pub time_base: TimeBase,
    /// The joints, in column order, with the softmax code's limits ([`select_joints`]).
    pub joints: Vec<JointSpec>,
    /// Joints the recording names otherwise: (name in the recording, name of the robot's
    /// joint), e.g. a driver's `joint1` for the URDF's `left_arm/joint_1`.
    pub rename: Vec<(String, String)>,
    /// The robot description they come from (for the manifest: name and file).
    pub robot: String,
    /// How to cut the recording.
    pub segmentation: Segmentation,
    /// The sequences' names (default `A`, `B`, ...; [`segment::names`]).
    pub names: Option<Vec<String>>,
    /// Network rate, Hz (spec section 6: 4).
    pub rate_hz: f64,
    /// The longest gap between a joint's samples inside a segment, s (default: two network
    /// periods).
    pub max_gap_s: Option<f64>,
    /// Clamp angles outside the limits instead of refusing them.
    pub clamp: bool,
    /// Cut every sequence to the shortest (a data set's sequences have equal lengths).
    pub trim: bool,
    /// Overwrite a data set in `out`.
    pub force: bool,
    /// The command line, for the manifest.
    pub command_line: Vec<String>,
}

impl ImportConfig {
    /// Defaults for `input` -> `out` on the robot `robot`: its learned joints, the whole
    /// recording as one sequence, 4 Hz, log times, topic `/joint_states`.
    pub fn new(
        input: impl Into<PathBuf>,
        out: impl Into<PathBuf>,
        robot: &RobotDescription,
    ) -> Self {
        ImportConfig {
            input: input.into(),
            out: out.into(),
            name: None,
            topic: DEFAULT_TOPIC.into(),
            time_base: TimeBase::Log,
            joints: robot.learned_joints(),
            rename: Vec::new(),
            robot: format!("{} ({})", robot.name(), robot.file()),
            segmentation: Segmentation::Whole,
            names: None,
            rate_hz: crate::paper::NETWORK_HZ,
            max_gap_s: None,
            clamp: false,
            trim: false,
            force: false,
            command_line: Vec::new(),
        }
    }

    /// The gap limit in effect, s.
    pub fn max_gap(&self) -> f64 {
        self.max_gap_s
            .unwrap_or(DEFAULT_MAX_GAP_PERIODS / self.rate_hz)
    }
}

/// The joints `names` of the robot with the softmax code's limits (any joint of its model),
/// or its learned joints when `names` is `None`.
pub fn select_joints(
    robot: &RobotDescription,
    names: Option<&[String]>,
) -> Result<Vec<JointSpec>, ImportError> {
    let Some(names) = names else {
        return Ok(robot.learned_joints());
    };
    if names.is_empty() {
        return Err(ImportError::option("--joints", "", "names no joint"));
    }
    let (lo, hi) = robot.code_limits();
    let model = robot.model();
    names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            if names[..i].contains(n) {
                return Err(ImportError::option(
                    "--joints",
                    names.join(","),
                    format!("'{n}' is given twice"),
                ));
            }
            let j = model.joint_index(n).ok_or_else(|| {
                ImportError::option(
                    "--joints",
                    names.join(","),
                    format!(
                        "'{n}' is not a joint of the robot '{}' (joints: {})",
                        robot.name(),
                        model.joint_names().join(", ")
                    ),
                )
            })?;
            Ok(JointSpec {
                name: n.clone(),
                min: lo[j],
                max: hi[j],
            })
        })
        .collect()
}

/// The names to look for in the recording, one per joint of `joints`: the joint's own name,
/// or the recorded name `rename` gives it.
pub fn recorded_names(
    joints: &[JointSpec],
    rename: &[(String, String)],
) -> Result<Vec<String>, ImportError> {
    let all = || {
        rename
            .iter()
            .map(|(a, b)| format!("{a}={b}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for (i, (_, to)) in rename.iter().enumerate() {
        if !joints.iter().any(|j| &j.name == to) {
            return Err(ImportError::option(
                "--rename",
                all(),
                format!("'{to}' is not one of the selected joints"),
            ));
        }
        if rename[..i].iter().any(|(_, t)| t == to) {
            return Err(ImportError::option(
                "--rename",
                all(),
                format!("'{to}' is renamed twice"),
            ));
        }
    }
    let names: Vec<String> = joints
        .iter()
        .map(|j| {
            rename
                .iter()
                .find(|(_, to)| *to == j.name)
                .map_or_else(|| j.name.clone(), |(from, _)| from.clone())
        })
        .collect();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(ImportError::option(
                "--rename",
                all(),
                format!("the recording's '{n}' would give two joints"),
            ));
        }
    }
    Ok(names)
}

/// The input format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Mcap,
    Csv,
}

/// The file to read: `input` itself, or the one `.mcap` file of a rosbag2 folder.
fn resolve(input: &Path) -> Result<(PathBuf, Format), ImportError> {
    let format_err = |reason: String| ImportError::Format {
        path: input.to_path_buf(),
        reason,
    };
    let path = if input.is_dir() {
        let entries = std::fs::read_dir(input).map_err(|source| ImportError::Io {
            path: input.to_path_buf(),
            source,
        })?;
        let mut mcaps: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
            .collect();
        mcaps.sort();
        match mcaps.len() {
            1 => mcaps.remove(0),
            0 => return Err(format_err("a folder without an .mcap file".into())),
            n => {
                return Err(format_err(format!(
                    "a folder with {n} .mcap files (a split recording); import each file"
                )))
            }
        }
    } else {
        input.to_path_buf()
    };
    let ext = path
        .extension()
        .and_then(|x| x.to_str())
        .map(str::to_ascii_lowercase);
    let format = match ext.as_deref() {
        Some("mcap") => Format::Mcap,
        Some("csv") => Format::Csv,
        _ => {
            return Err(ImportError::Format {
                path,
                reason: "not an .mcap or .csv file (the format is chosen by the extension)".into(),
            })
        }
    };
    Ok((path, format))
}

/// Estimated bytes of importing a file of `len` bytes: the file, its decoded messages or CSV
/// records (a few times the text) and the tracks; 8 bytes per byte of file, as
/// [`crate::io::memory::csv_bytes`] counts a CSV.
pub fn read_bytes(len: u64) -> f64 {
    crate::io::memory::csv_bytes(len)
}

/// An import's result, before it is written.
#[derive(Clone, Debug)]
pub struct Imported {
    /// The data set.
    pub dataset: Dataset,
    /// Its provenance.
    pub manifest: ImportManifest,
}

fn check_options(cfg: &ImportConfig) -> Result<(), ImportError> {
    if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0) {
        return Err(ImportError::option(
            "--rate",
            cfg.rate_hz,
            "must be finite and > 0 (Hz)",
        ));
    }
    if !(cfg.max_gap().is_finite() && cfg.max_gap() > 0.0) {
        return Err(ImportError::option(
            "--max-gap",
            cfg.max_gap(),
            "must be finite and > 0 (s)",
        ));
    }
    if cfg.joints.is_empty() {
        return Err(ImportError::option("--joints", "", "names no joint"));
    }
    Ok(())
}

/// Reads, cuts and resamples the recording of `cfg` into a data set (nothing is written).
pub fn build(cfg: &ImportConfig) -> Result<Imported, ImportError> {
    check_options(cfg)?;
    let (path, format) = resolve(&cfg.input)?;
    let len = std::fs::metadata(&path)
        .map_err(|source| ImportError::Io {
            path: path.clone(),
            source,
        })?
        .len();
    crate::io::memory::check(
        || format!("importing a file of {len} bytes"),
        read_bytes(len),
    )
    .map_err(|source| ImportError::TooLarge {
        path: path.clone(),
        source,
    })?;
    let bytes = std::fs::read(&path).map_err(|source| ImportError::Io {
        path: path.clone(),
        source,
    })?;
    let names = recorded_names(&cfg.joints, &cfg.rename)?;
    let (tracks, samples, topic, time_base, origin) = match format {
        Format::Mcap => {
            let (t, info) = mcap::read_mcap(&path, &cfg.topic, cfg.time_base, &names)?;
            (
                t,
                info.messages,
                Some(cfg.topic.clone()),
                cfg.time_base.to_string(),
                format!("{} ns since the epoch ({})", info.origin_ns, cfg.time_base),
            )
        }
        Format::Csv => {
            let (t, info) = csv::read_csv(&path, &bytes, &names)?;
            (
                t,
                info.rows,
                None,
                "csv".to_string(),
                format!("{} s (the first row's time)", info.origin_s),
            )
        }
    };
    let duration = tracks
        .iter()
        .map(|t| t.times[t.times.len() - 1])
        .fold(0.0, f64::max);
    let segments = cfg.segmentation.segments(duration)?;
    let seg_names = segment::names(cfg.names.as_deref(), segments.len())?;
    let mut columns: Vec<Vec<Vec<f64>>> = Vec::with_capacity(segments.len());
    let mut infos = Vec::with_capacity(segments.len());
    for (seg, name) in segments.iter().zip(&seg_names) {
        let (values, info) = segment_values(cfg, &path, &tracks, *seg, name, duration)?;
        columns.push(values);
        infos.push(info);
    }
    let shortest = infos.iter().map(|i| i.steps).min().unwrap_or(0);
    if !cfg.trim && infos.iter().any(|i| i.steps != shortest) {
        return Err(ImportError::UnequalLengths {
            path,
            lengths: infos
                .iter()
                .map(|i| format!("{}: {} steps", i.name, i.steps))
                .collect(),
        });
    }
    let nj = cfg.joints.len();
    let mut sequences = Vec::with_capacity(segments.len());
    for (cols, info) in columns.iter().zip(&mut infos) {
        info.steps_before_trim = info.steps;
        info.steps = shortest;
        let mut rows = Vec::with_capacity(shortest * nj);
        for k in 0..shortest {
            rows.extend(cols.iter().map(|c| c[k]));
        }
        sequences.push(Sequence::new(&info.name, &info.file, nj, rows)?);
    }
    let ds_name = cfg.name.clone().unwrap_or_else(|| {
        cfg.out
            .file_name()
            .map_or_else(|| "imported".into(), |n| n.to_string_lossy().into_owned())
    });
    let description = format!(
        "Imported from {} ({}) by `cargo xtask import`: {} segment(s) resampled to {} Hz by \
         linear interpolation between neighbouring samples; provenance in {MANIFEST_JSON}",
        path.display(),
        topic.as_deref().unwrap_or("CSV"),
        segments.len(),
        cfg.rate_hz
    );
    let dataset = Dataset::new(
        Manifest {
            name: ds_name,
            description: Some(description),
            rate_hz: cfg.rate_hz,
            provenance: Provenance {
                generator: GENERATOR.into(),
                seed: 0,
                version: env!("CARGO_PKG_VERSION").into(),
            },
            joints: cfg.joints.clone(),
            sequences: infos
                .iter()
                .map(|i| SequenceEntry {
                    file: i.file.clone(),
                    label: i.name.clone(),
                })
                .collect(),
        },
        sequences,
    )?;
    let manifest = ImportManifest {
        tool: "cargo xtask import (experiment::jobs::import)".into(),
        tool_version: env!("CARGO_PKG_VERSION").into(),
        command_line: cfg.command_line.clone(),
        input: manifest::InputInfo {
            path: path.display().to_string(),
            format: match format {
                Format::Mcap => "mcap",
                Format::Csv => "csv",
            }
            .into(),
            bytes: bytes.len() as u64,
            fnv1a64: format!("{:016x}", manifest::fnv1a64(&bytes)),
            samples,
        },
        topic,
        time_base,
        origin,
        robot: cfg.robot.clone(),
        rename: cfg.rename.iter().map(|(a, b)| format!("{a}={b}")).collect(),
        joints: cfg
            .joints
            .iter()
            .map(|j| manifest::JointInfo {
                name: j.name.clone(),
                min_rad: j.min,
                max_rad: j.max,
            })
            .collect(),
        rate_hz: cfg.rate_hz,
        interpolation: manifest::INTERPOLATION.into(),
        max_gap_s: cfg.max_gap(),
        clamp: cfg.clamp,
        trim: cfg.trim,
        segmentation: match cfg.segmentation {
            Segmentation::Whole => "whole",
            Segmentation::Ranges(_) => "ranges",
            Segmentation::Markers(_) => "markers",
        }
        .into(),
        segments: infos,
    };
    Ok(Imported { dataset, manifest })
}

/// One segment's columns (one `Vec` per joint, at the network steps) and its manifest entry.
fn segment_values(
    cfg: &ImportConfig,
    path: &Path,
    tracks: &[Track],
    seg: Segment,
    name: &str,
    duration: f64,
) -> Result<(Vec<Vec<f64>>, manifest::SegmentInfo), ImportError> {
    let outside = |reason: String| ImportError::SegmentOutside {
        path: path.to_path_buf(),
        segment: name.to_owned(),
        start: seg.start,
        end: seg.end,
        reason,
    };
    if seg.end > duration + 1e-9 {
        return Err(outside(format!(
            "the recording's samples span 0 s to {duration:.6} s"
        )));
    }
    let steps = resample::steps(seg, cfg.rate_hz);
    if steps < MIN_STEPS as f64 {
        return Err(ImportError::TooFewSamples {
            path: path.to_path_buf(),
            segment: name.to_owned(),
            start: seg.start,
            end: seg.end,
            steps: steps as usize,
            rate_hz: cfg.rate_hz,
            min: MIN_STEPS,
        });
    }
    let max_gap = cfg.max_gap();
    for track in tracks {
        resample::cover(track, seg).map_err(outside)?;
        if let Some((from, to)) = resample::first_gap(&track.times, seg, max_gap) {
            return Err(ImportError::Gap {
                path: path.to_path_buf(),
                joint: track.name.clone(),
                segment: name.to_owned(),
                start: seg.start,
                end: seg.end,
                from,
                to,
                gap: to - from,
                max_gap,
            });
        }
    }
    // the grid, the columns and the sequence's rows
    crate::io::memory::check(
        || format!("segment '{name}': {steps} steps of {} joints", tracks.len()),
        steps * 8.0 * (2.0 * tracks.len() as f64 + 1.0),
    )
    .map_err(|source| ImportError::TooLarge {
        path: path.to_path_buf(),
        source,
    })?;
    let grid = resample::grid(seg, cfg.rate_hz);
    let mut clamped = 0;
    let mut columns = Vec::with_capacity(tracks.len());
    for (track, spec) in tracks.iter().zip(&cfg.joints) {
        let mut col = resample::resample(track, &grid);
        for (v, &t) in col.iter_mut().zip(&grid) {
            if *v >= spec.min && *v <= spec.max {
                continue;
            }
            if !cfg.clamp {
                return Err(ImportError::OutOfLimits {
                    path: path.to_path_buf(),
                    joint: track.name.clone(),
                    segment: name.to_owned(),
                    time: t,
                    value: *v,
                    min: spec.min,
                    max: spec.max,
                });
            }
            *v = v.clamp(spec.min, spec.max);
            clamped += 1;
        }
        columns.push(col);
    }
    Ok((
        columns,
        manifest::SegmentInfo {
            name: name.to_owned(),
            file: format!("{name}.csv"),
            start_s: seg.start,
            end_s: seg.end,
            steps: grid.len(),
            steps_before_trim: grid.len(),
            clamped,
        },
    ))
}

/// What [`import`] wrote.
#[derive(Clone, Debug)]
pub struct ImportReport {
    /// The data-set directory.
    pub out: PathBuf,
    /// The provenance written to `manifest.json`.
    pub manifest: ImportManifest,
    /// Sequences, steps each, joints.
    pub shape: (usize, usize, usize),
}

impl std::fmt::Display for ImportReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = &self.manifest;
        writeln!(
            f,
            "imported {} ({}, {} samples{}) -> {}: {} sequence(s) of {} steps x {} joints at {} Hz",
            m.input.path,
            m.input.format,
            m.input.samples,
            m.topic
                .as_deref()
                .map_or(String::new(), |t| format!(" on {t}, {} time", m.time_base)),
            self.out.display(),
            self.shape.0,
            self.shape.1,
            self.shape.2,
            m.rate_hz
        )?;
        for s in &m.segments {
            writeln!(
                f,
                "  {}: {} s to {} s, {} steps{}{}",
                s.name,
                s.start_s,
                s.end_s,
                s.steps,
                if s.steps != s.steps_before_trim {
                    format!(" (trimmed from {})", s.steps_before_trim)
                } else {
                    String::new()
                },
                if s.clamped > 0 {
                    format!(", {} angle(s) clamped", s.clamped)
                } else {
                    String::new()
                }
            )?;
        }
        Ok(())
    }
}

/// Imports the recording of `cfg` ([`build`]) and writes the data set to `cfg.out`:
/// `manifest.json` first, then the CSVs and `manifest.toml` ([`write_dataset`]), each file
/// atomically. A data set already in `out` is kept unless `cfg.force`.
pub fn import(cfg: &ImportConfig) -> Result<ImportReport, Error> {
    if !cfg.force && cfg.out.join(MANIFEST_FILE).exists() {
        return Err(ImportError::OutputExists {
            dir: cfg.out.clone(),
        }
        .into());
    }
    let imported = build(cfg)?;
    std::fs::create_dir_all(&cfg.out).map_err(Error::io(&cfg.out))?;
    let json = serde_json::to_string_pretty(&imported.manifest).map_err(|e| {
        Error::from(hri_sim::Error::Config {
            path: cfg.out.join(MANIFEST_JSON),
            message: e.to_string(),
        })
    })?;
    let jpath = cfg.out.join(MANIFEST_JSON);
    crate::io::atomic::write_atomic(&jpath, format!("{json}\n").as_bytes())
        .map_err(Error::io(&jpath))?;
    write_dataset(&cfg.out, &imported.dataset)?;
    let ds = &imported.dataset;
    Ok(ImportReport {
        out: cfg.out.clone(),
        shape: (ds.sequences.len(), ds.steps(), ds.n_joints()),
        manifest: imported.manifest,
    })
}
