//! Weights as safetensors, the format PyTorch, NumPy and most ML tools read.
//!
//! The tensors are a relabelling of the weights file ([`crate::io`]): writing parses
//! a "QLMV" stream into named tensors, reading writes the stream back and hands it to
//! the same loader (`Qlmpc::load_weights`), so both formats hold the same numbers bit
//! for bit and the loader's checks apply to both. Names (`{net}` is `ensemble.{i}`,
//! `actor` or `critic`; `{norm}` is `ensemble.input_norm` or `ensemble.output_norm`):
//!
//! | tensor | dtype, shape | what |
//! |---|---|---|
//! | `{net}.layers.{l}.weight` | F32 [out, in] | layer l (PyTorch's nn.Linear layout: y = x W^T + b) |
//! | `{net}.layers.{l}.bias` | F32 [out] | |
//! | `{norm}.count`, `.mean`, `.m2`, `.min_std` | F64 [1], [d] | Welford normaliser, std = max(sqrt(m2 / count), min_std) |
//! | `optimizer.{net}.m`, `.v`, `.t` | F32 [params], I64 [1] | the learner's Adam moments, parameters in the weights file's order |
//!
//! Metadata: `format` ("qlmpvic-weights"), `format_version`, `{net}.activations`
//! (comma-separated: identity, relu, tanh), `ensemble.relative_setpoint`, and
//! `config`, the controller's configuration as Rust's `Debug` prints it. Loading
//! takes the networks and normalisers, as with the native format; the moments are
//! there for tools that continue the training.

use std::collections::{BTreeMap, HashMap};

use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;

use crate::io::{Reader, Writer};

pub const FORMAT: &str = "qlmpvic-weights";
pub const FORMAT_VERSION: &str = "1";

/// True when `bytes` look like a safetensors file (a little-endian header length, then JSON).
pub fn is_safetensors(bytes: &[u8]) -> bool {
    bytes.len() >= 9 && bytes[8] == b'{' && u64::from_le_bytes(bytes[..8].try_into().unwrap_or_default()) as usize + 8 <= bytes.len()
}

/// Named tensors (dtype, shape, little-endian bytes) and string metadata.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tensors {
    pub tensors: BTreeMap<String, (Dtype, Vec<usize>, Vec<u8>)>,
    pub metadata: HashMap<String, String>,
}

const ACTIVATIONS: [&str; 3] = ["identity", "relu", "tanh"];

impl Tensors {
    fn put_f32(&mut self, name: String, shape: Vec<usize>, v: &[f32]) {
        self.tensors.insert(name, (Dtype::F32, shape, v.iter().flat_map(|x| x.to_le_bytes()).collect()));
    }

    fn put_f64(&mut self, name: String, shape: Vec<usize>, v: &[f64]) {
        self.tensors.insert(name, (Dtype::F64, shape, v.iter().flat_map(|x| x.to_le_bytes()).collect()));
    }

    fn get(&self, name: &str, dtype: Dtype, shape: &[usize]) -> Result<&[u8], String> {
        let (d, s, b) = self.tensors.get(name).ok_or_else(|| format!("no tensor {name}"))?;
        if *d != dtype || s != shape {
            return Err(format!("tensor {name} is {d:?} {s:?}, expected {dtype:?} {shape:?}"));
        }
        Ok(b)
    }

    fn f32s(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, String> {
        Ok(self.get(name, Dtype::F32, shape)?.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect())
    }

    fn f64s(&self, name: &str, shape: &[usize]) -> Result<Vec<f64>, String> {
        Ok(self.get(name, Dtype::F64, shape)?.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect())
    }

    fn meta(&self, key: &str) -> Result<&str, String> {
        self.metadata.get(key).map(String::as_str).ok_or_else(|| format!("no metadata {key}"))
    }

    /// The safetensors file.
    pub fn to_bytes(&self) -> Vec<u8> {
        let views = self.tensors.iter().map(|(n, (d, s, b))| (n.as_str(), TensorView::new(*d, s.clone(), b).expect("sizes checked when put")));
        safetensors::serialize(views, Some(self.metadata.clone())).expect("tensor names are unique")
    }

    /// Reads a safetensors file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let st = SafeTensors::deserialize(bytes).map_err(|e| format!("not a safetensors file: {e}"))?;
        let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| format!("not a safetensors file: {e}"))?;
        let mut t = Tensors { metadata: meta.metadata().clone().unwrap_or_default(), ..Tensors::default() };
        for (name, view) in st.tensors() {
            t.tensors.insert(name, (view.dtype(), view.shape().to_vec(), view.data().to_vec()));
        }
        Ok(t)
    }

    // ---- from the weights stream --------------------------------------------

    fn read_mlp(&mut self, r: &mut Reader, net: &str) -> Result<(), String> {
        r.expect_tag(b"MLP1")?;
        let n = r.u32()? as usize;
        let sizes = (0..n).map(|_| r.u32().map(|s| s as usize)).collect::<Result<Vec<_>, _>>()?;
        let acts = (0..n.saturating_sub(1)).map(|_| r.u8()).collect::<Result<Vec<_>, _>>()?;
        let params = r.f32s()?;
        let names: Vec<&str> =
            acts.iter().map(|&a| ACTIVATIONS.get(a as usize).copied().ok_or(format!("{net}: activation code {a}"))).collect::<Result<_, _>>()?;
        self.metadata.insert(format!("{net}.activations"), names.join(","));
        let mut at = 0;
        for l in 0..n.saturating_sub(1) {
            let (i, o) = (sizes[l], sizes[l + 1]);
            let w = params.get(at..at + i * o).ok_or(format!("{net}: too few parameters"))?;
            // Stored in x out row-major; PyTorch's layout is out x in.
            let wt: Vec<f32> = (0..o).flat_map(|c| (0..i).map(move |k| w[k * o + c])).collect();
            self.put_f32(format!("{net}.layers.{l}.weight"), vec![o, i], &wt);
            let b = params.get(at + i * o..at + i * o + o).ok_or(format!("{net}: too few parameters"))?;
            self.put_f32(format!("{net}.layers.{l}.bias"), vec![o], b);
            at += i * o + o;
        }
        if at != params.len() {
            return Err(format!("{net}: {} parameters, its sizes need {at}", params.len()));
        }
        Ok(())
    }

    fn read_norm(&mut self, r: &mut Reader, norm: &str) -> Result<(), String> {
        r.expect_tag(b"NRM1")?;
        let d = r.u32()? as usize;
        self.put_f64(format!("{norm}.count"), vec![1], &[r.f64()?]);
        for part in ["mean", "m2", "min_std"] {
            let v = r.f64s()?;
            if v.len() != d {
                return Err(format!("{norm}.{part} has {} values for dimension {d}", v.len()));
            }
            self.put_f64(format!("{norm}.{part}"), vec![d], &v);
        }
        Ok(())
    }

    fn read_adam(&mut self, r: &mut Reader, net: &str) -> Result<(), String> {
        r.expect_tag(b"ADM1")?;
        let t = r.u64()?;
        self.tensors.insert(format!("optimizer.{net}.t"), (Dtype::I64, vec![1], (t as i64).to_le_bytes().to_vec()));
        for part in ["m", "v"] {
            let v = r.f32s()?;
            self.put_f32(format!("optimizer.{net}.{part}"), vec![v.len()], &v);
        }
        Ok(())
    }

    /// Tensors of a weights stream ("QLMV" v1, see `Qlmpc::save_weights`).
    pub fn from_weights(bytes: &[u8]) -> Result<Self, String> {
        let mut t = Tensors::default();
        t.metadata.insert("format".into(), FORMAT.into());
        t.metadata.insert("format_version".into(), FORMAT_VERSION.into());
        let mut r = Reader::new(bytes);
        r.expect_tag(b"QLMV")?;
        if r.u32()? != 1 {
            return Err("weights format version is not 1".into());
        }
        r.expect_tag(b"QLMP")?;
        let members = t.read_ensemble_head(&mut r)?;
        t.metadata.insert("ensemble.members".into(), members.to_string());
        for i in 0..members {
            t.read_mlp(&mut r, &format!("ensemble.{i}"))?;
        }
        t.read_mlp(&mut r, "actor")?;
        t.read_mlp(&mut r, "critic")?;
        if !r.at_end() {
            return Err("trailing bytes after the critic".into());
        }
        Ok(t)
    }

    fn read_ensemble_head(&mut self, r: &mut Reader) -> Result<usize, String> {
        r.expect_tag(b"ENS1")?;
        let members = r.u32()? as usize;
        self.read_norm(r, "ensemble.input_norm")?;
        self.metadata.insert("ensemble.relative_setpoint".into(), (r.u8()? != 0).to_string());
        self.read_norm(r, "ensemble.output_norm")?;
        Ok(members)
    }

    /// Adds the Adam moments of a learner's ensemble and actor streams (written with
    /// their optimizer: `Ensemble::write(w, true)`, `Actor::write(w, true)`).
    pub fn add_moments(&mut self, ensemble: &[u8], actor: &[u8]) -> Result<(), String> {
        let mut r = Reader::new(ensemble);
        let mut scratch = Tensors::default();
        let members = scratch.read_ensemble_head(&mut r)?;
        for i in 0..members {
            scratch.read_mlp(&mut r, "scratch")?;
            self.read_adam(&mut r, &format!("ensemble.{i}"))?;
        }
        let mut r = Reader::new(actor);
        scratch.read_mlp(&mut r, "scratch")?;
        if !r.at_end() {
            self.read_adam(&mut r, "actor")?;
        }
        Ok(())
    }

    // ---- back to the weights stream -----------------------------------------

    fn write_mlp(&self, w: &mut Writer, net: &str) -> Result<(), String> {
        let acts: Vec<u8> = self
            .meta(&format!("{net}.activations"))?
            .split(',')
            .map(|a| ACTIVATIONS.iter().position(|b| *b == a).map(|p| p as u8).ok_or(format!("{net}: unknown activation {a:?}")))
            .collect::<Result<_, _>>()?;
        let mut sizes = Vec::new();
        let mut params = Vec::new();
        for l in 0..acts.len() {
            let name = format!("{net}.layers.{l}.weight");
            let shape = self.tensors.get(&name).map(|(_, s, _)| s.clone()).ok_or(format!("no tensor {name}"))?;
            let [o, i] = shape[..] else { return Err(format!("{name} is not a matrix")) };
            if let Some(&prev) = sizes.last() {
                if prev != i {
                    return Err(format!("{name} takes {i} inputs, the layer before gives {prev}"));
                }
            } else {
                sizes.push(i);
            }
            sizes.push(o);
            let wt = self.f32s(&name, &[o, i])?;
            params.extend((0..i).flat_map(|k| (0..o).map(move |c| (k, c))).map(|(k, c)| wt[c * i + k]));
            params.extend(self.f32s(&format!("{net}.layers.{l}.bias"), &[o])?);
        }
        w.tag(b"MLP1");
        w.u32(sizes.len() as u32);
        sizes.iter().for_each(|&s| w.u32(s as u32));
        acts.iter().for_each(|&a| w.u8(a));
        w.f32s(&params);
        Ok(())
    }

    fn write_norm(&self, w: &mut Writer, norm: &str) -> Result<(), String> {
        let d = self.tensors.get(&format!("{norm}.mean")).map(|(_, s, _)| s.first().copied().unwrap_or(0)).ok_or(format!("no tensor {norm}.mean"))?;
        w.tag(b"NRM1");
        w.u32(d as u32);
        w.f64(self.f64s(&format!("{norm}.count"), &[1])?[0]);
        for part in ["mean", "m2", "min_std"] {
            w.f64s(&self.f64s(&format!("{norm}.{part}"), &[d])?);
        }
        Ok(())
    }

    /// Network `net` (`ensemble.{i}`, `actor`, `critic`) as this crate's [`crate::mlp::Mlp`].
    pub fn mlp(&self, net: &str) -> Result<crate::mlp::Mlp, String> {
        let mut w = Writer::default();
        self.write_mlp(&mut w, net)?;
        crate::mlp::Mlp::read(&mut Reader::new(&w.into_bytes()))
    }

    /// The weights stream ("QLMV" v1) these tensors hold.
    pub fn to_weights(&self) -> Result<Vec<u8>, String> {
        if self.meta("format")? != FORMAT {
            return Err(format!("metadata format is {:?}, not {FORMAT}", self.meta("format")?));
        }
        if self.meta("format_version")? != FORMAT_VERSION {
            return Err(format!("format_version {:?}, this build reads {FORMAT_VERSION}", self.meta("format_version")?));
        }
        let members: u32 = self.meta("ensemble.members")?.parse().map_err(|_| "ensemble.members is not a number")?;
        let mut w = Writer::default();
        w.tag(b"QLMV");
        w.u32(1);
        w.tag(b"QLMP");
        w.tag(b"ENS1");
        w.u32(members);
        self.write_norm(&mut w, "ensemble.input_norm")?;
        w.u8(u8::from(self.meta("ensemble.relative_setpoint")? == "true"));
        self.write_norm(&mut w, "ensemble.output_norm")?;
        for i in 0..members {
            self.write_mlp(&mut w, &format!("ensemble.{i}"))?;
        }
        self.write_mlp(&mut w, "actor")?;
        self.write_mlp(&mut w, "critic")?;
        Ok(w.into_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Qlmpc, QlmpcConfig};

    #[test]
    fn weights_round_trip_through_safetensors_bit_for_bit() {
        let mut q = Qlmpc::new(QlmpcConfig::default().with_seed(3));
        let weights = q.save_weights();
        let file = q.save_safetensors();
        assert!(is_safetensors(&file) && !is_safetensors(&weights));
        let t = Tensors::from_bytes(&file).unwrap();
        assert_eq!(t.to_weights().unwrap(), weights);
        assert_eq!(t.tensors["ensemble.0.layers.0.weight"].1, vec![q.config().ensemble.width, 5]);
        assert!(t.tensors.contains_key("optimizer.ensemble.0.m") && t.tensors.contains_key("optimizer.actor.v"));
        assert!(t.metadata["config"].starts_with("QlmpcConfig {") && t.metadata["config"].contains("seed: 3"));
        let mut other = Qlmpc::new(QlmpcConfig::default().with_seed(4));
        assert_ne!(other.save_weights(), weights);
        other.load_weights(&file).unwrap();
        assert_eq!(other.save_weights(), weights);
        let mut broken = t.clone();
        broken.tensors.remove("critic.layers.2.bias");
        assert!(Tensors::from_bytes(&broken.to_bytes()).unwrap().to_weights().unwrap_err().contains("critic.layers.2.bias"));
    }
}
