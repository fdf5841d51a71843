//! Weights any ML tool reads: `run --save-weights X.safetensors` writes a file that
//! Python's safetensors and NumPy load (shapes, a forward pass that matches the Rust
//! networks) and write back, and the file written back loads in Rust bit for bit.

use std::process::Command;

mod common;
use common::fmus::{python, run_ok, workspace};
use common::{qlmpvic, tmpdir};
use qlmpvic_control::tensors::Tensors;
use qlmpvic_control::{Qlmpc, QlmpcConfig};

#[test]
fn safetensors_weights_round_trip_rust_python_rust_bit_for_bit() {
    let dir = tmpdir("safetensors", "round-trip");
    let (file, back) = (dir.join("lab.safetensors"), dir.join("back.safetensors"));
    let native = dir.join("lab.weights");
    run_ok(qlmpvic().args(["run", "--plant", "lab", "--seconds", "20", "--seed", "5", "--save-weights"]).arg(&file).arg("--out").arg(dir.join("a")));
    run_ok(qlmpvic().args(["run", "--plant", "lab", "--seconds", "20", "--seed", "5", "--save-weights"]).arg(&native).arg("--out").arg(dir.join("b")));
    let script = workspace().join("tests/fmu/weights_check.py");
    let text = run_ok(Command::new(python()).arg(script).arg(&file).arg(&back));
    let line = text.lines().find(|l| l.starts_with('{')).unwrap_or_else(|| panic!("{text}"));
    let py: serde_json::Value = serde_json::from_str(line).unwrap();

    let ours = Tensors::from_bytes(&std::fs::read(&file).unwrap()).unwrap();
    for (net, x) in [("actor", &[0.1f32, -0.2, 0.3][..]), ("critic", &[0.1, -0.2, 0.3, 0.4, -0.5]), ("ensemble.0", &[0.1, -0.2, 0.3, 0.4, -0.5])] {
        let rust = ours.mlp(net).unwrap().predict(x);
        let numpy: Vec<f64> = py[net].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(rust.len(), numpy.len(), "{net}");
        for (r, n) in rust.iter().zip(&numpy) {
            assert!((*r as f64 - n).abs() <= 1e-5 * n.abs().max(1.0), "{net}: Rust {r} vs NumPy {n}");
        }
    }
    assert_eq!(py["tensors"].as_u64().unwrap() as usize, ours.tensors.len());

    // Written back by Python: the same tensors and metadata, and the same networks in Rust.
    let returned = Tensors::from_bytes(&std::fs::read(&back).unwrap()).unwrap();
    assert_eq!(returned, ours);
    let mut a = Qlmpc::new(QlmpcConfig::default());
    a.load_weights(&std::fs::read(&back).unwrap()).unwrap();
    let mut b = Qlmpc::new(QlmpcConfig::default());
    b.load_weights(&std::fs::read(&native).unwrap()).unwrap();
    assert_eq!(a.save_weights(), b.save_weights(), "the safetensors and native files of the same run hold different networks");
    assert!(ours.tensors.keys().any(|k| k.starts_with("optimizer.ensemble.")), "no optimizer moments");
    let _ = std::fs::remove_dir_all(&dir);
}
