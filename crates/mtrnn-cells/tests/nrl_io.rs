//! NRL's model directory and properties (`mtrnn_cells::nrl_io`, docs/nrl.md): NRL's fixture
//! parameters (`tests/fixtures/nrl/{small,paper}_f64`, the float64 dumps of NRL 42395a2)
//! written as NRL's text by an independent writer here, imported, give NRL's own forward
//! numbers; the project's writer and reader round-trip bit for bit; bad input is an error
//! naming the file and the problem.

use mtrnn_cells::nrl_io::{self, NrlError, NrlProps};
use mtrnn_cells::{AVars, Network, Workspace};
use std::path::{Path, PathBuf};

struct Npy {
    shape: Vec<usize>,
    data: Vec<f64>,
}

/// A float64 C-order `.npy` array.
fn npy(path: &Path) -> Npy {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..6], b"\x93NUMPY");
    let (hl, start) = match b[6] {
        1 => (u16::from_le_bytes([b[8], b[9]]) as usize, 10),
        _ => (
            u32::from_le_bytes(b[8..12].try_into().unwrap()) as usize,
            12,
        ),
    };
    let header = std::str::from_utf8(&b[start..start + hl]).unwrap();
    assert!(header.contains("'<f8'") && header.contains("'fortran_order': False"));
    let s = header.split("'shape': (").nth(1).unwrap();
    let shape: Vec<usize> = s[..s.find(')').unwrap()]
        .split(',')
        .filter(|x| !x.trim().is_empty())
        .map(|x| x.trim().parse().unwrap())
        .collect();
    let data: Vec<f64> = b[start + hl..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    Npy { shape, data }
}

fn fixture_dir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/nrl")
        .join(name)
}

/// The properties NRL was run with for a fixture (its `config.json`, README).
fn props_text(name: &str) -> String {
    let common = "datapath=data\nmodelpath=model\nnetwork=pvrnn\nepochs=10\nalpha=0.001\n\
                  beta1=0.9\nbeta2=0.999\nshuffle=false\nretrain=false\ngreedy=true\n\
                  dsoft=10\nsigma=0.2\n";
    let own = match name {
        "small_f64" => {
            "robot=cartesian\nactivejoints=1,1,1\nnsamples=1,1\nd=6,4\nz=2,1\nt=2,4\nw=0.3,0.3\n"
        }
        "paper_f64" => {
            "robot=torobo\nactivejoints=1,1,1,1,1,1,1,1,1,1,1,1,0,0,0,0\nnsamples=1,1,1\n\
                        d=40,10\nz=4,1\nt=2,10\nw=0.001,0.001\n"
        }
        _ => unreachable!(),
    };
    format!("# NRL fixture {name}\n{own}{common}")
}

fn props(name: &str) -> NrlProps {
    NrlProps::parse(&props_text(name), Path::new("props.d")).unwrap()
}

/// Writes a fixture's `init/` tensors as NRL's `save` lays them out (its names, its line order,
/// column-major), each value formatted by `fmt`: independent of `nrl_io::write_model_dir`.
fn write_nrl_dir(name: &str, dir: &Path, fmt: &dyn Fn(f64) -> String) -> (usize, usize) {
    let fx = fixture_dir(name).join("init");
    let p = props(name);
    let nl = p.d.len();
    let line = |m: &Npy| -> String {
        let (rows, cols) = (m.shape[0], m.shape.get(1).copied().unwrap_or(1));
        let mut v = Vec::new();
        for c in 0..cols {
            for r in 0..rows {
                v.push(fmt(m.data[r * cols + c]));
            }
        }
        v.join(",")
    };
    let load = |t: &str| npy(&fx.join(format!("{t}.npy")));
    let write = |f: &str, lines: Vec<String>| {
        std::fs::write(dir.join(f), lines.join("\n") + "\n").unwrap();
    };
    let mut prims_steps = (0, 0);
    for k in 0..nl {
        let mut w = vec!["Wdh", "Wzh", "Wdup", "Wdlp", "Wduq", "Wdlq"];
        if k > 0 {
            w.push("Wdh_bottom");
        }
        if k + 1 < nl {
            w.push("Wdh_top");
        }
        write(
            &format!("L{k}_w_p.d"),
            w.iter()
                .map(|n| line(&load(&format!("L{k}.{n}"))))
                .collect(),
        );
        write(
            &format!("L{k}_b_p.d"),
            ["Bh", "Bup", "Blp", "Buq", "Blq"]
                .iter()
                .map(|n| line(&load(&format!("L{k}.{n}"))))
                .collect(),
        );
        for a in ["au", "al"] {
            let m = load(&format!("L{k}.{a}"));
            let (pr, t, z) = (m.shape[0], m.shape[1], m.shape[2]);
            prims_steps = (pr, t);
            let lines = (0..pr * t)
                .map(|i| {
                    m.data[i * z..(i + 1) * z]
                        .iter()
                        .map(|&x| fmt(x))
                        .collect::<Vec<_>>()
                        .join(",")
                })
                .collect();
            write(&format!("L{k}_{a}_p.d"), lines);
        }
    }
    let (wo, bo) = (load("out.Wdo"), load("out.Bo"));
    let offsets: Vec<usize> = npy(&fixture_dir(name).join("code/offsets.npy"))
        .data
        .iter()
        .map(|&v| v as usize)
        .collect();
    let d0 = wo.shape[1];
    for j in 0..offsets.len() - 1 {
        let (a, b) = (offsets[j], offsets[j + 1]);
        let wj = Npy {
            shape: vec![b - a, d0],
            data: wo.data[a * d0..b * d0].to_vec(),
        };
        let bj = Npy {
            shape: vec![b - a],
            data: bo.data[a..b].to_vec(),
        };
        write(&format!("o{j}_w_p.d"), vec![line(&wj)]);
        write(&format!("o{j}_b_p.d"), vec![line(&bj)]);
    }
    std::fs::write(dir.join("epoch.d"), "0,0").unwrap();
    prims_steps
}

fn import(name: &str, dir: &Path, prims: usize, steps: usize) -> (Network<f64>, AVars<f64>) {
    let p = props(name);
    let names: Vec<String> = (0..p.active_indices().len())
        .map(|j| format!("j{j}"))
        .collect();
    let code = nrl_io::softmax_code(Path::new("props.d"), &p, &names).unwrap();
    nrl_io::read_model_dir::<f64>(dir, nrl_io::network_config(&p), code, prims, steps).unwrap()
}

/// `max |a - b| / max |b|`.
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// One forward pass of the imported network with NRL's epoch-1 noise; the worst relative
/// error of both chains' `d` and the outputs against NRL's `fwd/`.
fn forward_error(name: &str, net: &Network<f64>, a: &AVars<f64>) -> f64 {
    let fx = fixture_dir(name);
    let (prims, steps) = (a.layout.seqs, a.layout.steps);
    let mut ws = Workspace::new(net, prims, steps);
    let y = npy(&fx.join("targets/Y.npy"));
    let n = y.shape[3];
    for b in 0..prims {
        for t in 0..steps {
            let o = (b * steps + t) * n;
            ws.set_target(t, b, &y.data[o..o + n]);
        }
    }
    let e = npy(&fx.join("noise/epoch1.npy"));
    let width = e.shape[2];
    let mut off = 0;
    for k in 0..net.n_layers() {
        let z = net.config().layers[k].z;
        for t in 0..steps {
            for b in 0..prims {
                let src = &e.data[(b * steps + t) * width..];
                let col = t * prims + b;
                ws.prior_eps_mut(k).unwrap()[col * z..(col + 1) * z]
                    .copy_from_slice(&src[off..off + z]);
                ws.eps_mut(k)[col * z..(col + 1) * z].copy_from_slice(&src[off + z..off + 2 * z]);
            }
        }
        off += 2 * z;
    }
    ws.forward(net, a);
    let mut worst = 0.0f64;
    for k in 0..net.n_layers() {
        let d = net.config().layers[k].d;
        for (file, prior) in [("d_q", false), ("d_p", true)] {
            let want = npy(&fx.join(format!("fwd/L{k}.{file}.npy")));
            let mut got = vec![0.0; want.data.len()];
            for b in 0..prims {
                for t in 0..steps {
                    let s = if prior {
                        ws.prior_d(k, t + 1).unwrap()
                    } else {
                        ws.d(k, t + 1)
                    };
                    got[(b * steps + t) * d..(b * steps + t + 1) * d]
                        .copy_from_slice(&s[b * d..(b + 1) * d]);
                }
            }
            worst = worst.max(rel_err(&got, &want.data));
        }
    }
    let want = npy(&fx.join("fwd/X.npy"));
    let n = want.shape[2];
    let mut got = vec![0.0; want.data.len()];
    for b in 0..prims {
        for t in 0..steps {
            let o = (b * steps + t) * n;
            ws.output_into(t, b, &mut got[o..o + n]);
        }
    }
    worst.max(rel_err(&got, &want.data))
}

fn imported_forward(name: &str, fmt: &dyn Fn(f64) -> String) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let (prims, steps) = write_nrl_dir(name, dir.path(), fmt);
    let (net, a) = import(name, dir.path(), prims, steps);
    forward_error(name, &net, &a)
}

/// 17 significant digits: the float64 parameters exactly.
fn digits17(x: f64) -> String {
    format!("{x:.16e}")
}

/// NRL's own stream default, 6 significant digits (`%g`).
fn digits6(x: f64) -> String {
    format!("{x:.5e}")
}

#[test]
fn imported_fixture_parameters_give_nrls_forward_to_round_off() {
    for name in ["small_f64", "paper_f64"] {
        let exact = imported_forward(name, &digits17);
        let six = imported_forward(name, &digits6);
        eprintln!("{name}: 17 digits {exact:e}, 6 digits {six:e}");
        assert!(exact < 1e-12, "{name}, 17 digits: {exact:e}");
        // 6 digits perturb each parameter by <= 5e-6 relative; the states carry it on.
        assert!(six < 1e-4, "{name}, 6 digits: {six:e}");
        assert!(six > 1e-9, "{name}: 6 digits must be lossy ({six:e})");
    }
}

#[test]
fn written_model_directory_reads_back_bit_for_bit() {
    for name in ["small_f64", "paper_f64"] {
        let src = tempfile::tempdir().unwrap();
        let (prims, steps) = write_nrl_dir(name, src.path(), &digits17);
        let (net, a) = import(name, src.path(), prims, steps);
        // f64 and f32 (the model file's scalar), with extreme exponents.
        let mut net32: Network<f32> = net.cast();
        let a32: AVars<f32> = a.cast();
        let special = [1e-30f32, -3.4028235e38, 1.0e-40, 0.0, -0.0, 123456.79, 1e7];
        net32.params_mut()[..special.len()].copy_from_slice(&special);
        let out = tempfile::tempdir().unwrap();
        nrl_io::write_model_dir(out.path(), &net32, &a32, 7, 1.5).unwrap();
        let p = props(name);
        let (back, a_back) = nrl_io::read_model_dir::<f32>(
            out.path(),
            net32.config().clone(),
            net32.code().clone(),
            prims,
            steps,
        )
        .unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(back.params()), bits(net32.params()), "{name} params");
        assert_eq!(bits(&a_back.data), bits(&a32.data), "{name} a");
        assert_eq!(
            std::fs::read_to_string(out.path().join("epoch.d")).unwrap(),
            "7,1.5"
        );
        let out64 = tempfile::tempdir().unwrap();
        nrl_io::write_model_dir(out64.path(), &net, &a, 0, 0.0).unwrap();
        let (back, a_back) = nrl_io::read_model_dir::<f64>(
            out64.path(),
            nrl_io::network_config(&p),
            net.code().clone(),
            prims,
            steps,
        )
        .unwrap();
        assert_eq!(back.params(), net.params(), "{name} f64 params");
        assert_eq!(a_back.data, a.data, "{name} f64 a");
        // NRL's file set: 12 per layer, 6 per joint, epoch.d.
        let files = std::fs::read_dir(out.path()).unwrap().count();
        assert_eq!(files, 12 * p.d.len() + 6 * p.active_indices().len() + 1);
        let m = std::fs::read_to_string(out.path().join("L0_w_m.d")).unwrap();
        assert!(m.lines().all(|l| l.split(',').all(|t| t == "0")));
    }
}

fn props_err(text: &str) -> String {
    NrlProps::parse(text, Path::new("/x/props.d"))
        .unwrap_err()
        .to_string()
}

#[test]
fn properties_errors_name_the_file_the_line_and_the_key() {
    let good = props_text("small_f64");
    assert!(NrlProps::parse(&good, Path::new("p.d")).is_ok());
    let e = props_err(&good.replace("dsoft=10\n", ""));
    assert_eq!(e, "/x/props.d: required key 'dsoft' is missing");
    let e = props_err(&good.replace("d=6,4", "d=6,four"));
    assert_eq!(
        e,
        "/x/props.d: line 5: key 'd': 'four' is not a finite number"
    );
    let e = props_err(&good.replace("greedy=true", "greedy=True"));
    assert!(
        e.contains("line 18: key 'greedy': 'True' is neither"),
        "{e}"
    );
    let e = props_err(&good.replace("network=pvrnn", "network=pvrnnbeta"));
    assert!(
        e.starts_with("/x/props.d: key 'network' = pvrnnbeta: not supported: NRL's `pvrnnbeta`"),
        "{e}"
    );
    let e = props_err(&good.replace("robot=cartesian", "robot=nao"));
    assert!(e.contains("key 'robot' = nao: not supported"), "{e}");
    let e = props_err(&good.replace("activejoints=1,1,1", "activejoints=1,1"));
    assert!(
        e.contains("key 'activejoints': 2 flags, the cartesian robot has 3"),
        "{e}"
    );
    let e = props_err(&good.replace("z=2,1", "z=2"));
    assert!(e.contains("key 'z': 1 values, `d` gives 2 layers"), "{e}");
    let e = props_err(&good.replace("t=2,4", "t=2.7,4"));
    assert!(e.contains("line 7: key 't'"), "{e}");
    let e = props_err(&good.replace("t=2,4", "t=0,4"));
    assert!(
        e.contains("key 't'") && e.contains("must be finite and >= 1"),
        "{e}"
    );
    let e = props_err(&format!("{good}w=1,1\n"));
    assert!(e.contains("key 'w': given twice (first on line 8)"), "{e}");
    let e = props_err(&format!("{good}  \nnot a pair\n"));
    assert!(e.contains("line 22: key 'not a pair': no '='"), "{e}");
    let e = props_err(&good.replace("d=6,4", "d=6,4.5"));
    assert!(e.contains("4.5 is not a whole number"), "{e}");
    // Keys are trimmed and lower-cased; unknown keys are kept, not fatal.
    let p = NrlProps::parse(
        &good.replace("sigma=0.2", "  SIGMA = 0.2 \nlearning=fast"),
        Path::new("p.d"),
    )
    .unwrap();
    assert_eq!(
        (p.sigma, p.unknown),
        (0.2, vec![(21, "learning".to_owned())])
    );
    let e = NrlProps::load("/nonexistent/props.d")
        .unwrap_err()
        .to_string();
    assert_eq!(e, "/nonexistent/props.d: missing (no such file)");
    // The text written parses back to the same properties.
    let p = props("paper_f64");
    assert_eq!(NrlProps::parse(&p.to_text(), Path::new("p.d")).unwrap(), p);
}

#[test]
fn model_directory_errors_name_the_file_and_the_problem() {
    let name = "small_f64";
    let dir = tempfile::tempdir().unwrap();
    let (prims, steps) = write_nrl_dir(name, dir.path(), &digits17);
    let p = props(name);
    let names: Vec<String> = (0..3).map(|j| format!("j{j}")).collect();
    let code = nrl_io::softmax_code(Path::new("p.d"), &p, &names).unwrap();
    let read = |prims: usize| {
        nrl_io::read_model_dir::<f64>(
            dir.path(),
            nrl_io::network_config(&p),
            code.clone(),
            prims,
            steps,
        )
        .map(|_| ())
        .unwrap_err()
    };
    let path = |f: &str| dir.path().join(f).display().to_string();
    // More primitives than the file holds.
    let e = read(prims + 1).to_string();
    assert_eq!(
        e,
        format!(
            "{}: 24 lines, expected 36 (3 primitives x 12 steps, primitive-major)",
            path("L0_au_p.d")
        )
    );
    let edit = |f: &str, from: usize, to: &str| {
        let p = dir.path().join(f);
        let text = std::fs::read_to_string(&p).unwrap();
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        lines[from] = to.to_owned();
        std::fs::write(&p, lines.join("\n")).unwrap();
        text
    };
    let orig = edit("L1_w_p.d", 1, "0.5,0.25");
    let e = read(prims);
    assert!(matches!(e, NrlError::Count { .. }));
    assert_eq!(
        e.to_string(),
        format!(
            "{}: line 2 (Wzh (4 x 1, column-major)): 2 values, expected 4",
            path("L1_w_p.d")
        )
    );
    std::fs::write(dir.path().join("L1_w_p.d"), &orig).unwrap();
    let orig = edit("o2_b_p.d", 0, "0.1,0.2,abc,0.4,0.5,0.6,0.7,0.8,0.9,1.0");
    assert_eq!(
        read(prims).to_string(),
        format!(
            "{}: line 1, value 3: 'abc' is not a finite number",
            path("o2_b_p.d")
        )
    );
    std::fs::write(dir.path().join("o2_b_p.d"), &orig).unwrap();
    let orig = edit("L0_b_p.d", 0, "nan,0,0,0,0,0");
    assert!(read(prims)
        .to_string()
        .contains("value 1: 'nan' is not a finite number"));
    std::fs::write(dir.path().join("L0_b_p.d"), &orig).unwrap();
    std::fs::remove_file(dir.path().join("o1_w_p.d")).unwrap();
    assert_eq!(
        read(prims).to_string(),
        format!("{}: missing (no such file)", path("o1_w_p.d"))
    );
}

#[test]
fn data_files_read_degrees_and_name_bad_rows() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("primitive_0_0.csv");
    let lim = [(-50.0, 50.0); 3];
    std::fs::write(&f, "1,2,3,99\r\n-4.5,5,6,99\n\n").unwrap();
    let (v, extra) = nrl_io::read_primitive_csv(&f, &lim).unwrap();
    assert_eq!((v, extra), (vec![1.0, 2.0, 3.0, -4.5, 5.0, 6.0], 1));
    let show = f.display().to_string();
    std::fs::write(&f, "1,2,3\n1,2\n").unwrap();
    assert_eq!(
        nrl_io::read_primitive_csv(&f, &lim)
            .unwrap_err()
            .to_string(),
        format!("{show}: line 2 (one value per active joint, 3): 2 values, expected 3")
    );
    std::fs::write(&f, "1,2,3\n1,2,x\n").unwrap();
    assert!(nrl_io::read_primitive_csv(&f, &lim)
        .unwrap_err()
        .to_string()
        .ends_with("line 2, value 3: 'x' is not a finite number"));
    std::fs::write(&f, "1,2,3\n1,9999,3\n").unwrap();
    assert_eq!(
        nrl_io::read_primitive_csv(&f, &lim)
            .unwrap_err()
            .to_string(),
        format!("{show}: line 2, column 2: 9999 deg is outside the joint limits [-50, 50] deg")
    );
    let v = vec![0.1, -49.99999, 1e-9, 33.0, 0.0, 50.0];
    nrl_io::write_primitive_csv(&f, &v, 3).unwrap();
    assert_eq!(nrl_io::read_primitive_csv(&f, &lim).unwrap().0, v);
}

#[test]
fn unit_counts_are_nrls_or_an_error() {
    let p = props("paper_f64");
    let names: Vec<String> = (0..12).map(|j| format!("j{j}")).collect();
    let code = nrl_io::softmax_code(Path::new("p.d"), &p, &names).unwrap();
    assert_eq!(code.n_units(), 286);
    let mut q = p.clone();
    q.dsoft = 200.0; // 140 deg / 200 -> NRL 1 unit, the project at least 2
    let e = nrl_io::softmax_code(Path::new("p.d"), &q, &names)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("joint 1 (j1): NRL gives ceil(140/200) = 1"),
        "{e}"
    );
}

/// The model NRL trained and saved itself (`tests/fixtures/nrl-model/small`, README there),
/// imported, runs NRL's own forward pass (`forward.csv`, NRL's noise injected) to float32
/// round-off: NRL computes in float, the project here in f64 from the same float parameters.
#[test]
fn nrl_saved_model_imports_and_reproduces_nrls_forward() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/nrl-model/small");
    let props_path = dir.join("small.d");
    let p = NrlProps::load(&props_path).unwrap();
    let names: Vec<String> = (0..3).map(|j| format!("j{j}")).collect();
    let code = nrl_io::softmax_code(&props_path, &p, &names).unwrap();
    assert_eq!(code.n_units(), 30);
    let (prims, steps) = (2, 12);
    let (net32, a32) = nrl_io::read_model_dir::<f32>(
        &dir.join("model"),
        nrl_io::network_config(&p),
        code.clone(),
        prims,
        steps,
    )
    .unwrap();
    // The first value of L0_w_p.d (Wdh[0, 0]) is NRL's text exactly.
    assert_eq!(net32.params()[0], 0.465511f32);
    let (net, a): (Network<f64>, AVars<f64>) = (net32.cast(), a32.cast());
    let mut ws = Workspace::new(&net, prims, steps);
    let limits = vec![(-50.0, 50.0); 3];
    for b in 0..prims {
        let (deg, _) =
            nrl_io::read_primitive_csv(&dir.join(format!("data/primitive_{b}_0.csv")), &limits)
                .unwrap();
        for t in 0..steps {
            let rad: Vec<f64> = deg[t * 3..t * 3 + 3]
                .iter()
                .map(|d| d.to_radians())
                .collect();
            let mut y = vec![0.0; 30];
            code.encode(&rad, &mut y, &mut Default::default()).unwrap();
            ws.set_target(t, b, &y);
        }
    }
    let text = std::fs::read_to_string(dir.join("forward.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), prims * steps);
    let (zs, ds) = ([2usize, 1], [6usize, 4]);
    for row in &rows {
        let (b, t) = (row[0] as usize, row[1] as usize);
        let col = t * prims + b;
        let mut o = 2;
        for (k, &z) in zs.iter().enumerate() {
            ws.prior_eps_mut(k).unwrap()[col * z..(col + 1) * z].copy_from_slice(&row[o..o + z]);
            ws.eps_mut(k)[col * z..(col + 1) * z].copy_from_slice(&row[o + z..o + 2 * z]);
            o += 2 * z;
        }
    }
    ws.forward(&net, &a);
    let (mut worst_d, mut worst_x) = (0.0f64, 0.0f64);
    for row in &rows {
        let (b, t) = (row[0] as usize, row[1] as usize);
        let mut o = 2 + 6;
        for (k, &d) in ds.iter().enumerate() {
            let q = &ws.d(k, t + 1)[b * d..(b + 1) * d];
            let pr = &ws.prior_d(k, t + 1).unwrap()[b * d..(b + 1) * d];
            for i in 0..d {
                worst_d = worst_d.max((q[i] - row[o + i]).abs());
                worst_d = worst_d.max((pr[i] - row[o + d + i]).abs());
            }
            o += 2 * d;
        }
        let mut x = vec![0.0; 30];
        ws.output_into(t, b, &mut x);
        for (i, xi) in x.iter().enumerate() {
            worst_x = worst_x.max((xi - row[o + i]).abs());
        }
    }
    eprintln!("NRL-saved model: d max abs error {worst_d:e}, X {worst_x:e}");
    // Measured 2.3e-7 and 3.6e-8; a wrong mapping gives O(0.1).
    assert!(worst_d < 1e-6, "d: {worst_d:e}");
    assert!(worst_x < 1e-6, "X: {worst_x:e}");
}
