//! `cargo xtask draw`: the robot drawn from its forward kinematics (docs/recordings.md).
//!
//! Without `--input`: every sequence of a data set as a row of postures, front and side views
//! (the paper's Fig. 3 from `datasets/primitives`: `docs/figures/fig3_primitives.{png,svg}`).
//! With `--input` (a `.mcap` recording or a trajectory CSV): a strip of snapshots
//! `<out>.{png,svg}` and an animated GIF `<out>.gif`.

use std::path::{Path, PathBuf};

use clap::Args;
use hri_record::draw::{save_animation, spaced, with_suffix, Snapshot, Strip, StripRow};
use hri_record::traj::Trajectory;
use hri_record::TfTree;

use crate::Res;

/// Arguments of `cargo xtask draw`.
#[derive(Args)]
pub struct DrawArgs {
    /// A recording (`.mcap`, its `/joint_states`) or a trajectory CSV (a header of joint names).
    /// Without it, the sequences of `--dataset` are drawn.
    #[arg(long)]
    input: Option<PathBuf>,
    /// The data set drawn without `--input` (every `*.csv` in it, one row each).
    #[arg(long, default_value = "datasets/primitives")]
    dataset: PathBuf,
    /// Output stem: `<out>.png`, `<out>.svg` (and `<out>.gif` with `--input`). Default:
    /// `docs/figures/fig3_primitives` without `--input`, else the input's path without its
    /// extension.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Snapshots per row, evenly spaced over the time window.
    #[arg(long, default_value_t = 6)]
    snapshots: usize,
    /// Start of the time window, s.
    #[arg(long)]
    from: Option<f64>,
    /// End of the time window, s.
    #[arg(long)]
    to: Option<f64>,
    /// Rate of CSV rows, Hz (the data sets: 4).
    #[arg(long, default_value_t = 4.0)]
    rate: f64,
    /// Frames per second of simulated time in the GIF (played in real time).
    #[arg(long, default_value_t = 4.0)]
    fps: f64,
    /// Do not write the GIF.
    #[arg(long)]
    no_gif: bool,
    /// Title of the figure.
    #[arg(long)]
    title: Option<String>,
    /// The robot drawn: its description file (`crates/torobo-model/robots/<name>/<name>.toml`);
    /// default: a recording's own (`/robot_description`), else the Torobo.
    #[arg(long)]
    robot: Option<PathBuf>,
}

/// Indices of the postures in the window `[from, to]`.
fn window(t: &Trajectory, from: Option<f64>, to: Option<f64>) -> Vec<usize> {
    let lo = from.unwrap_or(f64::NEG_INFINITY);
    let hi = to.unwrap_or(f64::INFINITY);
    (0..t.times.len())
        .filter(|&i| t.times[i] >= lo - 1e-9 && t.times[i] <= hi + 1e-9)
        .collect()
}

fn row(title: &str, t: &Trajectory, idx: &[usize], k: usize) -> StripRow {
    StripRow {
        title: title.to_string(),
        snapshots: spaced(idx.len(), k)
            .into_iter()
            .map(|i| Snapshot {
                label: format!("t = {:.2} s", t.times[idx[i]]),
                q: t.q[idx[i]].clone(),
            })
            .collect(),
    }
}

fn nonempty(idx: &[usize], what: &Path) -> Res {
    if idx.is_empty() {
        return Err(format!("{}: no posture in the time window", what.display()).into());
    }
    Ok(())
}

/// Runs `cargo xtask draw`.
pub fn main(a: DrawArgs) -> Res {
    if a.snapshots == 0 || a.snapshots > 40 {
        return Err(format!("--snapshots {} must be in 1..=40", a.snapshots).into());
    }
    if !(a.fps.is_finite() && a.fps > 0.0 && a.fps <= 100.0) {
        return Err(format!("--fps {} must be in (0, 100]", a.fps).into());
    }
    // A recording's own robot (its /robot_description) unless --robot names one.
    let recorded = match (&a.robot, &a.input) {
        (None, Some(input)) if input.extension().is_some_and(|x| x == "mcap") => {
            let limit = experiment::io::memory::memory_limit()?.bytes;
            TfTree::from_recording(input, limit)?
        }
        _ => None,
    };
    let mut tf = match (&a.robot, recorded) {
        (Some(p), _) => TfTree::for_robot(&torobo_model::RobotDescription::from_file(p)?)?,
        (None, Some(tf)) => tf,
        (None, None) => TfTree::torobo()?,
    };
    let names = tf.model().joint_names().to_vec();
    let cell = (230, 250);
    match &a.input {
        None => {
            let mut files: Vec<PathBuf> = std::fs::read_dir(&a.dataset)
                .map_err(|e| format!("{}: {e}", a.dataset.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "csv"))
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(format!("{}: no CSV sequences", a.dataset.display()).into());
            }
            let mut rows = Vec::new();
            for f in &files {
                let t = Trajectory::from_csv(f, &names, a.rate)?;
                let idx = window(&t, a.from, a.to);
                nonempty(&idx, f)?;
                let label = f
                    .file_stem()
                    .map_or(String::new(), |s| s.to_string_lossy().into());
                rows.push(row(&format!("primitive {label}"), &t, &idx, a.snapshots));
            }
            let title = a.title.clone().unwrap_or_else(|| {
                format!(
                    "The primitives as postures ({})",
                    a.dataset
                        .file_name()
                        .map_or(String::new(), |s| s.to_string_lossy().into())
                )
            });
            let strip = Strip::new(&mut tf, &title, &rows, cell)?;
            let out = a
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("docs/figures/fig3_primitives"));
            let (png, svg) = strip.save(&out)?;
            println!("wrote {} and {}", png.display(), svg.display());
        }
        Some(input) => {
            // A recording's file and decompressed chunks stay within the memory limit.
            let limit = experiment::io::memory::memory_limit()?.bytes;
            let t = Trajectory::load(input, &names, a.rate, limit)?;
            let idx = window(&t, a.from, a.to);
            nonempty(&idx, input)?;
            let stem = input
                .file_stem()
                .map_or(String::new(), |s| s.to_string_lossy().into());
            let title = a.title.clone().unwrap_or_else(|| stem.clone());
            let out = a.out.clone().unwrap_or_else(|| input.with_extension(""));
            let strip = Strip::new(&mut tf, &title, &[row(&stem, &t, &idx, a.snapshots)], cell)?;
            let (png, svg) = strip.save(&out)?;
            println!("wrote {} and {}", png.display(), svg.display());
            if !a.no_gif {
                // One frame per 1/fps s of the trajectory's time.
                let mut frames = Vec::new();
                let mut next = f64::NEG_INFINITY;
                for &i in &idx {
                    if t.times[i] + 1e-9 >= next {
                        frames.push(Snapshot {
                            label: format!("t = {:.2} s", t.times[i]),
                            q: t.q[i].clone(),
                        });
                        next = t.times[i] + 1.0 / a.fps;
                    }
                }
                let gif = with_suffix(&out, "gif");
                let delay = (1000.0 / a.fps).round() as u32;
                save_animation(&mut tf, &title, &frames, cell, delay, &gif)?;
                println!("wrote {} ({} frames)", gif.display(), frames.len());
            }
        }
    }
    Ok(())
}
