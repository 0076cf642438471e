//! Little-endian binary encoding of a render's state (a learned render's checkpoint,
//! [`crate::render::learned::LearnedState`]): values appended to a `Vec<u8>`, read back by a
//! [`Reader`] that checks every length before it takes it (a damaged file is an error, never
//! a panic or an allocation beyond the file's own size).

use anyhow::{bail, Result};

/// Appends values to a byte vector.
pub trait Put {
    fn put_u8(&mut self, v: u8);
    fn put_u32(&mut self, v: u32);
    fn put_u64(&mut self, v: u64);
    fn put_f32(&mut self, v: f32);
    fn put_f64(&mut self, v: f64);
}

impl Put for Vec<u8> {
    fn put_u8(&mut self, v: u8) {
        self.push(v);
    }
    fn put_u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_f32(&mut self, v: f32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_f64(&mut self, v: f64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
}

/// Reads what [`Put`] wrote, in the same order.
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Reader<'a> {
        Reader { bytes, at: 0 }
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        match self.at.checked_add(n) {
            Some(end) if end <= self.bytes.len() => {
                let s = &self.bytes[self.at..end];
                self.at = end;
                Ok(s)
            }
            _ => bail!("the state ends early (byte {} of {}, {n} more wanted)", self.at, self.bytes.len()),
        }
    }

    /// Checks that `count` items of `size` bytes can follow, before a vector of them is made.
    pub fn expect(&self, count: usize, size: usize) -> Result<()> {
        match count.checked_mul(size) {
            Some(n) if n <= self.bytes.len() - self.at => Ok(()),
            _ => bail!("the state ends early ({count} items of {size} bytes at byte {})", self.at),
        }
    }

    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub fn f32(&mut self) -> Result<f32> {
        Ok(f32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }

    /// `count` items read by `f`, checked to fit in what is left first (`size`: bytes each).
    pub fn vec<T>(&mut self, count: usize, size: usize, mut f: impl FnMut(&mut Self) -> Result<T>) -> Result<Vec<T>> {
        self.expect(count, size)?;
        (0..count).map(|_| f(self)).collect()
    }

    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<()> {
        if self.at != self.bytes.len() {
            bail!("{} bytes of the state are left over", self.bytes.len() - self.at);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_read_back_and_short_input_is_an_error() {
        let mut b = Vec::new();
        b.put_u8(7);
        b.put_u32(0xdead_beef);
        b.put_u64(u64::MAX - 1);
        b.put_f32(-0.0);
        b.put_f64(f64::MIN_POSITIVE);
        let mut r = Reader::new(&b);
        assert_eq!(r.u8().unwrap(), 7);
        assert_eq!(r.u32().unwrap(), 0xdead_beef);
        assert_eq!(r.u64().unwrap(), u64::MAX - 1);
        assert_eq!(r.f32().unwrap().to_bits(), (-0.0f32).to_bits());
        assert_eq!(r.f64().unwrap(), f64::MIN_POSITIVE);
        r.finish().unwrap();
        assert!(r.u8().is_err());
        // A count that claims more than is there fails before allocating.
        let mut r = Reader::new(&b);
        assert!(r.vec(usize::MAX / 2, 8, |r| r.u64()).is_err());
        assert!(r.vec(4, 8, |r| r.u64()).is_err());
        assert!(Reader::new(&b[..3]).u32().is_err());
        assert!(Reader::new(&b).finish().is_err());
    }
}
