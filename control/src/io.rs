//! The weights file format: a little-endian binary stream of tagged sections.
//!
//! ```text
//! file    := "QLMV" u32:version(=1) section*
//! MLP1    := "MLP1" u32:n  u32:size[n]  u8:activation[n-1]  f32s:params
//!            activation: 0 identity, 1 ReLU, 2 tanh; params: per layer W (in x out,
//!            row-major) then b (out)
//! NRM1    := "NRM1" u32:dim f64:count f64s:mean f64s:m2 f64s:min_std
//! f32s    := u64:len f32[len]       f64s := u64:len f64[len]
//! RNG1    := "RNG1" u64[4]:state u8:has_spare f64:spare
//! ```
//!
//! A full controller state (FMU get/set state, `Qlmpc::save_state`) uses the same
//! primitives, with optimizer moments and generators included:
//! ```text
//! state   := "QLMS" u32:version(=1) u8:learning u8:pretrained ENS1+ADM1+RNG1 MLP1+ADM1 MLP1 RNG1
//!            guard ring:transitions ring:labels pending last stats
//! ```
//!
//! A controller's file holds its normalisers and networks in a fixed order (see
//! `Qlmpc::save_weights`). Optimizer moments are not part of a weights file but are
//! part of a full state snapshot, which uses the same primitives.

/// Byte sink for the format above.
#[derive(Default, Debug, Clone)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    pub fn tag(&mut self, t: &[u8; 4]) {
        self.buf.extend_from_slice(t);
    }
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(*x);
        }
    }
    pub fn bool(&mut self, v: bool) {
        self.u8(v as u8);
    }
    pub fn rng(&mut self, r: &crate::rng::Rng) {
        let (s, spare) = r.state();
        self.tag(b"RNG1");
        for v in s {
            self.u64(v);
        }
        self.bool(spare.is_some());
        self.f64(spare.unwrap_or(0.0));
    }
}

/// Byte source for the format above; every read is bounds-checked.
#[derive(Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }
    pub fn at_end(&self) -> bool {
        self.pos == self.buf.len()
    }
    /// The bytes not read yet.
    pub fn rest(&self) -> &'a [u8] {
        &self.buf[self.pos..]
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.buf.len() - self.pos < n {
            return Err(format!("truncated at byte {}", self.pos));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn expect_tag(&mut self, t: &[u8; 4]) -> Result<(), String> {
        let at = self.pos;
        let got = self.take(4)?;
        if got != t {
            return Err(format!("expected section {:?} at byte {at}, found {:?}", String::from_utf8_lossy(t), String::from_utf8_lossy(got)));
        }
        Ok(())
    }
    pub fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    pub fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn len(&mut self, elem: usize) -> Result<usize, String> {
        let n = self.u64()? as usize;
        if n > (self.buf.len() - self.pos) / elem {
            return Err(format!("array of {n} elements runs past the end"));
        }
        Ok(n)
    }
    pub fn f32s(&mut self) -> Result<Vec<f32>, String> {
        let n = self.len(4)?;
        let bytes = self.take(n * 4)?;
        Ok(bytes.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect())
    }
    pub fn bool(&mut self) -> Result<bool, String> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(format!("byte {} is {v}, not a boolean", self.pos - 1)),
        }
    }
    pub fn rng(&mut self) -> Result<crate::rng::Rng, String> {
        self.expect_tag(b"RNG1")?;
        let s = [self.u64()?, self.u64()?, self.u64()?, self.u64()?];
        let has = self.bool()?;
        let spare = self.f64()?;
        Ok(crate::rng::Rng::from_state(s, has.then_some(spare)))
    }
    /// `N` f64 values in a row (no length prefix).
    pub fn f64_array<const N: usize>(&mut self) -> Result<[f64; N], String> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.len(8)?;
        let bytes = self.take(n * 8)?;
        Ok(bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect())
    }
}
