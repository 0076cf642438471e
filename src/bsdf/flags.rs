//! What a BSDF (or one of its sampled lobes) is: delta, glossy or diffuse, reflection or
//! transmission. The integrator and the termination policies ask these flags, never the
//! BSDF's variant, so a new model needs only to report its flags truthfully.

use std::fmt;

#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct BsdfFlags(u8);

impl BsdfFlags {
    pub const NONE: BsdfFlags = BsdfFlags(0);
    pub const DELTA_REFLECTION: BsdfFlags = BsdfFlags(1);
    pub const DELTA_TRANSMISSION: BsdfFlags = BsdfFlags(2);
    pub const GLOSSY_REFLECTION: BsdfFlags = BsdfFlags(4);
    pub const GLOSSY_TRANSMISSION: BsdfFlags = BsdfFlags(8);
    pub const DIFFUSE_REFLECTION: BsdfFlags = BsdfFlags(16);
    pub const DIFFUSE_TRANSMISSION: BsdfFlags = BsdfFlags(32);
    /// A null event: the ray passes unchanged (the transparent part of Mitsuba's `mask`).
    /// Sampled like a delta lobe, but never traced by lobe counts (see `is_delta_only`).
    pub const NULL: BsdfFlags = BsdfFlags(64);
    pub const DELTA: BsdfFlags = BsdfFlags(1 | 2);
    pub const GLOSSY: BsdfFlags = BsdfFlags(4 | 8);
    pub const DIFFUSE: BsdfFlags = BsdfFlags(16 | 32);
    /// Lobes with a density (light sampling and MIS apply to them).
    pub const SMOOTH: BsdfFlags = BsdfFlags(4 | 8 | 16 | 32);
    pub const REFLECTION: BsdfFlags = BsdfFlags(1 | 4 | 16);
    pub const TRANSMISSION: BsdfFlags = BsdfFlags(2 | 8 | 32);

    #[inline]
    pub const fn union(self, o: BsdfFlags) -> BsdfFlags {
        BsdfFlags(self.0 | o.0)
    }
    /// Every flag of `o` is set.
    #[inline]
    pub const fn contains(self, o: BsdfFlags) -> bool {
        self.0 & o.0 == o.0
    }
    /// Some flag of `o` is set.
    #[inline]
    pub const fn intersects(self, o: BsdfFlags) -> bool {
        self.0 & o.0 != 0
    }
    #[inline]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// Some lobe has a density: next-event estimation is worth doing.
    #[inline]
    pub const fn has_smooth(self) -> bool {
        self.intersects(BsdfFlags::SMOOTH)
    }
    /// Every lobe is a delta (and there is at least one), and none is a null event.
    #[inline]
    pub const fn is_delta_only(self) -> bool {
        !self.is_empty() && !self.has_smooth() && !self.intersects(BsdfFlags::NULL)
    }
    /// A delta lobe or a null event (no density: MIS does not apply after it).
    #[inline]
    pub const fn is_singular(self) -> bool {
        self.intersects(BsdfFlags(1 | 2 | 64))
    }
    /// A delta reflection and a delta transmission, as at a smooth dielectric interface.
    #[inline]
    pub const fn is_delta_interface(self) -> bool {
        self.is_delta_only() && self.contains(BsdfFlags::DELTA)
    }
}

impl std::ops::BitOr for BsdfFlags {
    type Output = BsdfFlags;
    fn bitor(self, o: BsdfFlags) -> BsdfFlags {
        self.union(o)
    }
}

impl fmt::Debug for BsdfFlags {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names = [
            "delta-reflection",
            "delta-transmission",
            "glossy-reflection",
            "glossy-transmission",
            "diffuse-reflection",
            "diffuse-transmission",
            "null",
        ];
        let set: Vec<&str> =
            names.iter().enumerate().filter(|(i, _)| self.0 & (1 << i) != 0).map(|(_, n)| *n).collect();
        write!(f, "BsdfFlags({})", set.join("|"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predicates() {
        let glass = BsdfFlags::DELTA_REFLECTION | BsdfFlags::DELTA_TRANSMISSION;
        assert!(glass.is_delta_only() && glass.is_delta_interface() && !glass.has_smooth());
        assert!(BsdfFlags::DELTA_REFLECTION.is_delta_only() && !BsdfFlags::DELTA_REFLECTION.is_delta_interface());
        let plastic = BsdfFlags::DELTA_REFLECTION | BsdfFlags::DIFFUSE_REFLECTION;
        assert!(plastic.has_smooth() && !plastic.is_delta_only());
        assert!(!BsdfFlags::NONE.is_delta_only() && !BsdfFlags::NONE.has_smooth());
        assert_eq!(format!("{glass:?}"), "BsdfFlags(delta-reflection|delta-transmission)");
    }
}
