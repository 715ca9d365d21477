//! Little-endian byte codec shared by checkpoint files and the MPI messages between ranks:
//! f64 bits travel unchanged (restarts and distributed runs stay bit-identical), sequences carry
//! a u64 length prefix, and a reader never trusts a length longer than its remaining input.
use crate::homogenize::{Linearization, StepIncrement};
use crate::material::BulkResponse;
use crate::multiscale::PointState;
use crate::voigt::{Strain, Stress, Tangent};

/// Appends values to a byte buffer.
#[derive(Debug, Default, Clone)]
pub struct ByteWriter(pub Vec<u8>);

impl ByteWriter {
    pub fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.f64(x));
    }
    pub fn u64s(&mut self, v: impl ExactSizeIterator<Item = u64>) {
        self.u64(v.len() as u64);
        v.for_each(|x| self.u64(x));
    }
    pub fn bools(&mut self, v: &[bool]) {
        self.u64(v.len() as u64);
        self.0.extend(v.iter().map(|&b| b as u8));
    }
    pub fn string(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.extend_from_slice(s.as_bytes());
    }
    pub fn strain(&mut self, e: &Strain) {
        self.f64s(e.as_slice());
    }
    pub fn tangent(&mut self, c: &Tangent) {
        self.f64s(c.as_slice());
    }
    pub fn response(&mut self, r: &BulkResponse) {
        self.f64s(r.stress.as_slice());
        self.f64(r.szz);
        self.tangent(&r.tangent);
    }
    pub fn point_state(&mut self, p: &PointState) {
        self.f64s(&p.u);
        self.f64s(&p.history);
        self.f64(p.time);
        self.strain(&p.strain);
        self.response(&p.committed);
        self.0.push(p.localized as u8);
        self.linearization(p.linearization.as_ref());
        self.0.push(p.lu as u8);
        self.0.push(p.factored.is_some() as u8);
        if let Some(f) = &p.factored {
            self.f64s(f);
        }
    }
    /// An optional RVE predictor: a presence byte, then its parts (each optional part with its
    /// own presence byte).
    pub fn linearization(&mut self, l: Option<&Linearization>) {
        self.0.push(l.is_some() as u8);
        let Some(l) = l else { return };
        self.strain(&l.strain);
        self.f64s(&l.u);
        self.f64(l.dt);
        self.0.push(l.response.is_some() as u8);
        if let Some(r) = &l.response {
            self.u64(r.len() as u64);
            r.iter().for_each(|v| self.f64s(v));
        }
        self.0.push(l.step.is_some() as u8);
        if let Some(st) = &l.step {
            self.f64s(&st.du);
            self.strain(&st.de);
            self.f64(st.dt);
        }
    }
}

/// Reads what [`ByteWriter`] wrote; every method returns `None` on short or malformed input.
#[derive(Debug, Clone)]
pub struct ByteReader<B: AsRef<[u8]>> {
    data: B,
    pos: usize,
}

impl<B: AsRef<[u8]>> ByteReader<B> {
    /// Reader of `data` from byte `pos`.
    pub fn new(data: B, pos: usize) -> Self {
        ByteReader { data, pos }
    }
    /// True when every byte has been read.
    pub fn at_end(&self) -> bool {
        self.pos == self.data.as_ref().len()
    }
    /// Number of bytes of the whole input.
    pub fn input_len(&self) -> usize {
        self.data.as_ref().len()
    }
    pub fn take(&mut self, n: usize) -> Option<&[u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.data.as_ref().get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }
    pub fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    /// A sequence length; every element takes at least one byte, so a corrupt length cannot
    /// make the caller allocate wildly.
    pub fn count(&mut self) -> Option<usize> {
        let n = usize::try_from(self.u64()?).ok()?;
        (n <= self.data.as_ref().len() - self.pos).then_some(n)
    }
    pub fn f64(&mut self) -> Option<f64> {
        self.u64().map(f64::from_bits)
    }
    pub fn f64s(&mut self) -> Option<Vec<f64>> {
        let n = self.count()?;
        (0..n).map(|_| self.f64()).collect()
    }
    pub fn u64s(&mut self) -> Option<Vec<u64>> {
        let n = self.count()?;
        (0..n).map(|_| self.u64()).collect()
    }
    pub fn bools(&mut self) -> Option<Vec<bool>> {
        let n = self.count()?;
        Some(self.take(n)?.iter().map(|&b| b != 0).collect())
    }
    pub fn string(&mut self) -> Option<String> {
        let n = self.count()?;
        String::from_utf8(self.take(n)?.to_vec()).ok()
    }
    pub fn strain(&mut self) -> Option<Strain> {
        let v = self.f64s()?;
        (v.len() == 3).then(|| Strain::from_column_slice(&v))
    }
    pub fn tangent(&mut self) -> Option<Tangent> {
        let v = self.f64s()?;
        (v.len() == 9).then(|| Tangent::from_column_slice(&v))
    }
    pub fn response(&mut self) -> Option<BulkResponse> {
        let s = self.f64s()?;
        let szz = self.f64()?;
        let tangent = self.tangent()?;
        (s.len() == 3).then(|| BulkResponse { stress: Stress::from_column_slice(&s), szz, tangent })
    }
    pub fn point_state(&mut self) -> Option<PointState> {
        let (u, history, time, strain, committed) = (self.f64s()?, self.f64s()?, self.f64()?, self.strain()?, self.response()?);
        let localized = self.take(1)?[0] != 0;
        let linearization = self.linearization()?;
        let lu = self.flag()?;
        let factored = if self.flag()? { Some(self.f64s()?) } else { None };
        Some(PointState { u, history, time, strain, committed, localized, linearization, lu, factored })
    }
    /// What [`ByteWriter::linearization`] wrote: `Some(None)` for an absent predictor.
    pub fn linearization(&mut self) -> Option<Option<Linearization>> {
        if !self.flag()? {
            return Some(None);
        }
        let (strain, u, dt) = (self.strain()?, self.f64s()?, self.f64()?);
        let response = if self.flag()? {
            let n = self.count()?;
            Some((0..n).map(|_| self.f64s()).collect::<Option<Vec<_>>>()?)
        } else {
            None
        };
        let step = if self.flag()? { Some(StepIncrement { du: self.f64s()?, de: self.strain()?, dt: self.f64()? }) } else { None };
        Some(Some(Linearization { strain, u, dt, response, step }))
    }
    fn flag(&mut self) -> Option<bool> {
        Some(self.take(1)?[0] != 0)
    }
}

#[cfg(test)]
mod tests {
    //! Round trips of every value kind and refusal of truncated input: the checkpoint and MPI
    //! layers rely on exact bit round trips (restart and rank outputs must be bit-identical).
    use super::*;

    fn state() -> PointState {
        PointState {
            u: vec![1.0, -0.0, f64::MIN_POSITIVE],
            history: vec![0.25; 4],
            time: 1.5,
            strain: Strain::new(1e-3, -2e-4, 3e-5),
            committed: BulkResponse { stress: Stress::new(1.0, 2.0, 3.0), szz: 0.5, tangent: Tangent::from_fn(|i, j| (3 * i + j) as f64 + 0.1) },
            localized: true,
            linearization: Some(Linearization {
                strain: Strain::new(1e-3, -2e-4, 3e-5),
                u: vec![1.0, -0.0, f64::MIN_POSITIVE],
                dt: 0.05,
                response: Some(vec![vec![0.5, 1e-300, -2.0]; 3]),
                step: Some(StepIncrement { du: vec![1e-9, -3.0, 0.0], de: Strain::new(1e-4, 0.0, -1e-5), dt: 0.1 }),
            }),
            lu: true,
            factored: Some(vec![4.0, -1.0, 1e-300]),
        }
    }

    #[test]
    fn every_kind_round_trips_bit_exactly() {
        let mut w = ByteWriter::default();
        w.u64(u64::MAX);
        w.f64(std::f64::consts::PI);
        w.u64s([3u64, 4].into_iter());
        w.bools(&[true, false]);
        w.string("élément 7");
        w.point_state(&state());
        let mut r = ByteReader::new(&w.0[..], 0);
        assert_eq!(r.u64(), Some(u64::MAX));
        assert_eq!(r.f64().map(f64::to_bits), Some(std::f64::consts::PI.to_bits()));
        assert_eq!(r.u64s(), Some(vec![3, 4]));
        assert_eq!(r.bools(), Some(vec![true, false]));
        assert_eq!(r.string().as_deref(), Some("élément 7"));
        assert_eq!(r.point_state(), Some(state()));
        assert!(r.at_end());
    }

    #[test]
    fn truncated_or_corrupt_input_is_refused() {
        let mut w = ByteWriter::default();
        w.point_state(&state());
        for cut in [0, 7, 8, w.0.len() / 2, w.0.len() - 1] {
            assert_eq!(ByteReader::new(&w.0[..cut], 0).point_state(), None, "cut at {cut}");
        }
        // A length prefix larger than the input is refused before any allocation.
        let mut huge = ByteWriter::default();
        huge.u64(u64::MAX / 2);
        assert_eq!(ByteReader::new(&huge.0[..], 0).f64s(), None);
    }
}
