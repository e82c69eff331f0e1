//! Safetensors export/import: bit-exact round trips, the documented element of every tensor
//! kind (explicit index arithmetic on the flat layout), coverage of every parameter, the
//! import's errors, and the evaluation dump.

use mtrnn_cells::export::{
    export_safetensors, import_safetensors, read_eval_dump, write_eval_dump, TensorData,
};
use mtrnn_cells::{AVars, LayerConfig, Network, NetworkConfig};
use pvrnn_core::{rng_from_seed, JointSpec, SoftmaxCode};
use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Three layers so that one layer (the middle) has both W_bu and W_td.
fn config() -> NetworkConfig {
    let l = |d, z, tau: f64, w: f64| LayerConfig { d, z, tau, w };
    NetworkConfig {
        layers: vec![l(5, 2, 2.0, 0.001), l(4, 3, 5.5, 0.01), l(3, 1, 10.0, 1e-4)],
        ..NetworkConfig::paper(0.0)
    }
}

fn code() -> SoftmaxCode {
    let j = |name: &str, min: f64, max: f64| JointSpec {
        name: name.into(),
        min,
        max,
    };
    SoftmaxCode::new(
        vec![j("left_arm/joint_1", -1.134, 4.276), j("x", -0.3, 1.1)],
        0.4,
        0.2,
    )
    .unwrap()
}

fn model(seqs: usize, steps: usize) -> (Network<f32>, AVars<f32>) {
    let mut rng = rng_from_seed(11);
    let net = Network::<f32>::new(config(), code(), &mut rng).unwrap();
    let mut a = AVars::<f32>::zeros(net.config(), seqs, steps);
    a.init(net.config(), &mut rng);
    (net, a)
}

fn tmp(name: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    (dir, p)
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Reads tensor `name` as (shape, f32 values), independently of the crate's reader.
fn tensor(bytes: &[u8], name: &str) -> (Vec<usize>, Vec<f32>) {
    let st = SafeTensors::deserialize(bytes).unwrap();
    let t = st.tensor(name).unwrap();
    assert_eq!(t.dtype(), Dtype::F32, "{name}");
    let v = t
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    (t.shape().to_vec(), v)
}

type Raw = (
    Vec<(String, Dtype, Vec<usize>, Vec<u8>)>,
    HashMap<String, String>,
);

fn read_raw(path: &Path) -> Raw {
    let bytes = std::fs::read(path).unwrap();
    let (_, meta) = SafeTensors::read_metadata(&bytes).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let ts = st
        .tensors()
        .into_iter()
        .map(|(n, t)| (n, t.dtype(), t.shape().to_vec(), t.data().to_vec()))
        .collect();
    (ts, meta.metadata().clone().unwrap())
}

fn write_raw(path: &Path, raw: &Raw) {
    let views: Vec<_> = raw
        .0
        .iter()
        .map(|(n, d, s, b)| (n.clone(), TensorView::new(*d, s.clone(), b).unwrap()))
        .collect();
    std::fs::write(
        path,
        safetensors::serialize(views, Some(raw.1.clone())).unwrap(),
    )
    .unwrap();
}

fn import_err(path: &Path) -> String {
    let e = import_safetensors(path).unwrap_err().to_string();
    assert!(e.starts_with(&path.display().to_string()), "{e}");
    e
}

#[test]
fn export_import_round_trips_bit_for_bit() {
    let (_dir, p) = tmp("model.safetensors");
    let (net, a) = model(3, 4);
    export_safetensors(&p, &net, Some(&a), &BTreeMap::new()).unwrap();
    let (net2, a2) = import_safetensors(&p).unwrap();
    let a2 = a2.expect("a-variables were exported");
    assert_eq!(net2.config(), net.config());
    assert_eq!(net2.code(), net.code());
    assert_eq!(net2.layout(), net.layout());
    assert_eq!(bits(net2.params()), bits(net.params()));
    assert_eq!(a2.layout, a.layout);
    assert_eq!(bits(&a2.data), bits(&a.data));
    // Without a-variables.
    export_safetensors(&p, &net, None, &BTreeMap::new()).unwrap();
    let (net3, a3) = import_safetensors(&p).unwrap();
    assert!(a3.is_none());
    assert_eq!(bits(net3.params()), bits(net.params()));
    // The paper's network too.
    let mut rng = rng_from_seed(2);
    let paper = Network::<f32>::new(
        NetworkConfig::paper(1e-4),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .unwrap();
    export_safetensors(&p, &paper, None, &BTreeMap::new()).unwrap();
    assert_eq!(import_safetensors(&p).unwrap().0, paper);
}

#[test]
fn each_tensor_holds_the_parameter_at_the_documented_index() {
    let (_dir, p) = tmp("model.safetensors");
    let (net, a) = model(3, 4);
    export_safetensors(&p, &net, Some(&a), &BTreeMap::new()).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let c = &net.config().layers;
    let pr = net.params();
    let lay = &net.layout().layers;
    let (d0, d1, d2) = (c[0].d, c[1].d, c[2].d);
    let (z0, z1, z2) = (c[0].z, c[1].z, c[2].z);
    let n_out = net.code().n_units();

    // W_in of layer k is d_k x in_k column-major; columns [W_dd | W_zd | W_bu | W_td].
    let (s, v) = tensor(&bytes, "layer0.W_dd");
    assert_eq!(s, [d0, d0]);
    assert_eq!(v[3 * d0 + 1], pr[lay[0].w_in + 3 + d0]);
    let (s, v) = tensor(&bytes, "layer0.W_zd");
    assert_eq!(s, [d0, z0]);
    assert_eq!(v[4 * z0 + 1], pr[lay[0].w_in + 4 + (d0 + 1) * d0]);
    let (s, v) = tensor(&bytes, "layer0.W_td");
    assert_eq!(s, [d0, d1]);
    assert_eq!(v[2 * d1 + 3], pr[lay[0].w_in + 2 + (d0 + z0 + 3) * d0]);
    let (s, v) = tensor(&bytes, "layer1.W_bu");
    assert_eq!(s, [d1, d0]);
    assert_eq!(v[3 * d0 + 4], pr[lay[1].w_in + 3 + (d1 + z1 + 4) * d1]);
    let (s, v) = tensor(&bytes, "layer1.W_td");
    assert_eq!(s, [d1, d2]);
    assert_eq!(v[d2 + 2], pr[lay[1].w_in + 1 + (d1 + z1 + d0 + 2) * d1]);
    let (s, v) = tensor(&bytes, "layer2.W_bu");
    assert_eq!(s, [d2, d1]);
    assert_eq!(v[2 * d1 + 3], pr[lay[2].w_in + 2 + (d2 + z2 + 3) * d2]);
    let st = SafeTensors::deserialize(&bytes).unwrap();
    assert!(st.tensor("layer0.W_bu").is_err() && st.tensor("layer2.W_td").is_err());
    let (s, v) = tensor(&bytes, "layer1.b_h");
    assert_eq!(s, [d1]);
    assert_eq!(v[2], pr[lay[1].b_h + 2]);

    // W_head of layer k is 4 z_k x d_k column-major, rows [mu_p; sigma_p; mu_q; sigma_q].
    for (h, name) in ["mu_p", "sigma_p", "mu_q", "sigma_q"].iter().enumerate() {
        let (s, v) = tensor(&bytes, &format!("layer1.W_{name}"));
        assert_eq!(s, [z1, d1]);
        assert_eq!(v[2 * d1 + 3], pr[lay[1].w_head + (h * z1 + 2) + 3 * 4 * z1]);
        let (s, v) = tensor(&bytes, &format!("layer1.b_{name}"));
        assert_eq!(s, [z1]);
        assert_eq!(v[1], pr[lay[1].b_head + h * z1 + 1]);
    }

    // W_dx is n_out x d_0 column-major.
    let (s, v) = tensor(&bytes, "out.W_dx");
    assert_eq!(s, [n_out, d0]);
    assert_eq!(v[7 * d0 + 4], pr[net.layout().w_out + 7 + 4 * n_out]);
    let (s, v) = tensor(&bytes, "out.b_x");
    assert_eq!(s, [n_out]);
    assert_eq!(v[n_out - 1], pr[net.layout().b_out + n_out - 1]);

    // a-variables of layer k: 2 z_k x (T B) column-major, column t B + b, rows [a_mu; a_sigma].
    let (seqs, steps) = (3, 4);
    let (b, t, i) = (2, 1, 2);
    let col = t * seqs + b;
    let (s, v) = tensor(&bytes, "a.layer1.a_mu");
    assert_eq!(s, [seqs, steps, z1]);
    assert_eq!(
        v[(b * steps + t) * z1 + i],
        a.data[a.layout.offsets[1] + col * 2 * z1 + i]
    );
    let (s, v) = tensor(&bytes, "a.layer1.a_sigma");
    assert_eq!(s, [seqs, steps, z1]);
    assert_eq!(
        v[(b * steps + t) * z1 + i],
        a.data[a.layout.offsets[1] + col * 2 * z1 + z1 + i]
    );
}

#[test]
fn tensors_cover_every_parameter_exactly_once() {
    let (_dir, p) = tmp("model.safetensors");
    let (mut net, mut a) = model(2, 3);
    net.params_mut()
        .iter_mut()
        .enumerate()
        .for_each(|(i, x)| *x = i as f32);
    a.data
        .iter_mut()
        .enumerate()
        .for_each(|(i, x)| *x = -(i as f32));
    export_safetensors(&p, &net, Some(&a), &BTreeMap::new()).unwrap();
    let (raw, _) = read_raw(&p);
    let mut seen_p = vec![0u32; net.params().len()];
    let mut seen_a = vec![0u32; a.data.len()];
    for (name, _, _, bytes) in &raw {
        for c in bytes.chunks_exact(4) {
            let x = f32::from_le_bytes(c.try_into().unwrap());
            if name.starts_with("a.") {
                seen_a[(-x) as usize] += 1;
            } else {
                seen_p[x as usize] += 1;
            }
        }
    }
    assert!(seen_p.iter().all(|&n| n == 1), "{seen_p:?}");
    assert!(seen_a.iter().all(|&n| n == 1), "{seen_a:?}");
    // W_in blocks 3 + 4 + 3, b_h 3, heads 8 per layer, out 2, a-variables 2 per layer.
    assert_eq!(raw.len(), 10 + 3 + 24 + 2 + 6);
}

#[test]
fn metadata_has_config_code_and_per_layer_values() {
    let (_dir, p) = tmp("model.safetensors");
    let (net, a) = model(3, 4);
    let mut user = BTreeMap::new();
    user.insert("seed".to_string(), "42".to_string());
    export_safetensors(&p, &net, Some(&a), &user).unwrap();
    let (_, meta) = read_raw(&p);
    assert_eq!(meta["format"], "pvrnn-hri/network");
    assert_eq!(meta["format_version"], "1");
    assert_eq!(meta["scalar"], "f32");
    assert_eq!(meta["seed"], "42");
    let cfg: NetworkConfig = serde_json::from_str(&meta["config"]).unwrap();
    assert_eq!(&cfg, net.config());
    let code: serde_json::Value = serde_json::from_str(&meta["softmax_code"]).unwrap();
    assert_eq!(code["offsets"], serde_json::json!(net.code().offsets()));
    assert_eq!(code["joints"][0]["name"], "left_arm/joint_1");
    assert_eq!(code["joints"][0]["min"], serde_json::json!(-1.134));
    assert_eq!(meta["layer1.tau"], "5.5");
    assert_eq!(meta["layer2.w"], "0.0001");
    assert_eq!(meta["n_out"], net.code().n_units().to_string());
    assert_eq!(
        (meta["a.seqs"].as_str(), meta["a.steps"].as_str()),
        ("3", "4")
    );
    // A user key may not shadow one of ours.
    user.insert("config".to_string(), "{}".to_string());
    let e = export_safetensors(&p, &net, None, &user)
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("metadata 'config': reserved key, written by the exporter"),
        "{e}"
    );
}

#[test]
fn a_user_edited_file_comes_back() {
    let (_dir, p) = tmp("model.safetensors");
    let (net, a) = model(3, 4);
    export_safetensors(&p, &net, Some(&a), &BTreeMap::new()).unwrap();
    let mut raw = read_raw(&p);
    let t = raw.0.iter_mut().find(|t| t.0 == "layer0.W_mu_q").unwrap();
    // Row 1, column 3 of a [z0, d0] = [2, 5] tensor.
    t.3[(5 + 3) * 4..(5 + 3) * 4 + 4].copy_from_slice(&42f32.to_le_bytes());
    write_raw(&p, &raw);
    let (net2, _) = import_safetensors(&p).unwrap();
    let z0 = 2;
    let i = net.layout().layers[0].w_head + (2 * z0 + 1) + 3 * 4 * z0;
    assert_eq!(net2.params()[i], 42.0);
    let changed = (0..net.params().len())
        .filter(|&j| net.params()[j].to_bits() != net2.params()[j].to_bits())
        .count();
    assert_eq!(changed, 1);
}

#[test]
fn import_rejects_missing_misshapen_and_unknown_tensors() {
    let (_dir, p) = tmp("model.safetensors");
    let (net, a) = model(3, 4);
    export_safetensors(&p, &net, Some(&a), &BTreeMap::new()).unwrap();
    let good = read_raw(&p);

    let mut raw = good.clone();
    raw.0.retain(|t| t.0 != "layer1.W_bu");
    write_raw(&p, &raw);
    assert!(import_err(&p).ends_with("tensor 'layer1.W_bu' is missing"));

    let mut raw = good.clone();
    raw.0.retain(|t| t.0 != "a.layer2.a_sigma");
    write_raw(&p, &raw);
    assert!(import_err(&p).ends_with("tensor 'a.layer2.a_sigma' is missing"));

    let mut raw = good.clone();
    raw.0.iter_mut().find(|t| t.0 == "layer0.W_dd").unwrap().2 = vec![25];
    write_raw(&p, &raw);
    assert!(import_err(&p).ends_with("tensor 'layer0.W_dd' has shape [25], expected [5, 5]"));

    // a-variables whose step count disagrees between layers.
    let mut raw = good.clone();
    let t = raw.0.iter_mut().find(|t| t.0 == "a.layer1.a_mu").unwrap();
    t.2 = vec![3, 2, 6];
    write_raw(&p, &raw);
    assert!(
        import_err(&p).ends_with("tensor 'a.layer1.a_mu' has shape [3, 2, 6], expected [3, 4, 3]")
    );

    let mut raw = good.clone();
    raw.0
        .push(("layer0.W_extra".into(), Dtype::F32, vec![1], vec![0; 4]));
    write_raw(&p, &raw);
    assert!(import_err(&p)
        .ends_with("unexpected tensor 'layer0.W_extra' (not part of this network's export)"));

    let mut raw = good.clone();
    let t = raw.0.iter_mut().find(|t| t.0 == "out.b_x").unwrap();
    t.1 = Dtype::F64;
    t.2 = vec![t.2[0] / 2];
    write_raw(&p, &raw);
    assert!(import_err(&p).ends_with("tensor 'out.b_x' has dtype F64, expected F32"));

    let mut raw = good.clone();
    let t = raw.0.iter_mut().find(|t| t.0 == "layer2.b_h").unwrap();
    t.3[8..12].copy_from_slice(&f32::NAN.to_le_bytes());
    write_raw(&p, &raw);
    assert!(import_err(&p).ends_with("layer2.b_h[2] = NaN is not finite"));
}

#[test]
fn import_checks_the_metadata() {
    let (_dir, p) = tmp("model.safetensors");
    let (net, a) = model(3, 4);
    export_safetensors(&p, &net, Some(&a), &BTreeMap::new()).unwrap();
    let good = read_raw(&p);
    let with = |key: &str, value: Option<&str>| {
        let mut raw = good.clone();
        match value {
            Some(v) => raw.1.insert(key.into(), v.into()),
            None => raw.1.remove(key),
        };
        write_raw(&p, &raw);
        import_err(&p)
    };
    assert!(with("config", None).ends_with("metadata 'config': missing"));
    assert!(with("format", Some("other")).contains("'other', expected 'pvrnn-hri/network'"));
    assert!(with("format_version", Some("2")).ends_with("2, this build reads 1"));
    assert!(with("layer1.tau", Some("6"))
        .ends_with("metadata 'layer1.tau': 6 disagrees with the config's 5.5"));
    assert!(with("a.steps", Some("5")).contains("metadata 'a.steps': 5 disagrees"));
    assert!(with("config", Some("{\"layers\": 3}")).contains("metadata 'config': invalid type"));
    let mut cfg = net.config().clone();
    cfg.layers[0].w = -1.0;
    let e = with("config", Some(&serde_json::to_string(&cfg).unwrap()));
    assert!(
        e.ends_with(": network config: `layers[0].w` = -1: must be finite and >= 0"),
        "{e}"
    );
    // A config that changes a size makes the tensors' shapes wrong, naming the first.
    cfg.layers[0].w = 0.001;
    cfg.layers[0].d = 6;
    let e = with("config", Some(&serde_json::to_string(&cfg).unwrap()));
    assert!(
        e.ends_with("tensor 'layer0.W_dd' has shape [5, 5], expected [6, 6]"),
        "{e}"
    );
    std::fs::write(&p, b"not a safetensors file").unwrap();
    assert!(import_err(&p).contains("safetensors: "));
}

#[test]
fn export_refuses_mismatched_a_variables() {
    let (_dir, p) = tmp("model.safetensors");
    let (net, mut a) = model(3, 4);
    a.data.pop();
    let e = export_safetensors(&p, &net, Some(&a), &BTreeMap::new())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("a-variables has 143 values, the configuration needs 144"),
        "{e}"
    );
    assert!(!p.exists());
    let empty = NetworkConfig {
        layers: vec![],
        ..net.config().clone()
    };
    let e = Network::from_parts(empty, net.code().clone(), net.params().to_vec())
        .unwrap_err()
        .to_string();
    assert_eq!(e, "`layers` = []: at least one layer is needed");
}

#[test]
fn eval_dump_round_trips() {
    let (dir, p) = tmp("eval.safetensors");
    let tensors = vec![
        (
            "noise.layer0".to_string(),
            vec![2, 3],
            TensorData::from(vec![0.1f64, -2.5, 1e-300, 3.0, f64::MAX, -0.0]),
        ),
        (
            "loss.recon".to_string(),
            vec![],
            TensorData::from(vec![17.25f64]),
        ),
        (
            "grad.out.b_x".to_string(),
            vec![4],
            TensorData::from(vec![1f32, 2.0, -3.0, 0.5]),
        ),
    ];
    let mut meta = BTreeMap::new();
    meta.insert("epoch".to_string(), "50000".to_string());
    write_eval_dump(&p, &tensors, &meta).unwrap();
    let back = read_eval_dump(&p).unwrap();
    assert_eq!(back.metadata, meta);
    let mut want = tensors.clone();
    want.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(back.tensors.len(), 3);
    for (got, want) in back.tensors.iter().zip(&want) {
        assert_eq!(got.0, want.0);
        assert_eq!(got.1, want.1);
        match (&got.2, &want.2) {
            (TensorData::F64(g), TensorData::F64(w)) => assert_eq!(
                g.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                w.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            ),
            (g, w) => assert_eq!(g, w),
        }
    }
    let err = |t: &[(String, Vec<usize>, TensorData)], m: &BTreeMap<String, String>| {
        write_eval_dump(&p, t, m).unwrap_err().to_string()
    };
    let e = err(&[tensors[0].clone(), tensors[0].clone()], &meta);
    assert!(e.ends_with("tensor 'noise.layer0': duplicate name"), "{e}");
    let bad = ("x".to_string(), vec![2, 2], TensorData::from(vec![1f64; 5]));
    let e = err(&[bad], &meta);
    assert!(
        e.ends_with("tensor 'x': shape [2, 2] does not hold 5 values"),
        "{e}"
    );
    let mut m = meta.clone();
    m.insert("format".into(), "mine".into());
    assert!(err(&tensors, &m).contains("metadata 'format': reserved key"));
    // A network export is not an evaluation dump.
    let (net, _) = model(1, 1);
    let q = dir.path().join("model.safetensors");
    export_safetensors(&q, &net, None, &BTreeMap::new()).unwrap();
    let e = read_eval_dump(&q).unwrap_err().to_string();
    assert!(
        e.ends_with("metadata 'format': 'pvrnn-hri/network', expected 'pvrnn-hri/eval'"),
        "{e}"
    );
}
