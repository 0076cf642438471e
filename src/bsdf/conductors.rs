//! Mitsuba's named conductors (`<string name="material" value="Au"/>`): the RGB complex index
//! of refraction (eta, k) that Mitsuba 3's RGB variants compute from each material's spectral
//! data, tabulated by `reference/make_conductor_table.py` from Mitsuba itself.

include!("conductors_table.rs");

/// (eta, k) of a named conductor, or None for an unknown name.
pub fn named_conductor(name: &str) -> Option<([f32; 3], [f32; 3])> {
    CONDUCTORS.iter().find(|(n, _, _)| *n == name).map(|&(_, eta, k)| (eta, k))
}

/// The names, for error messages.
pub fn conductor_names() -> Vec<&'static str> {
    CONDUCTORS.iter().map(|(n, _, _)| *n).collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn known_values() {
        // Gold as Mitsuba 3.9.1 scalar_rgb reports it.
        let (eta, k) = super::named_conductor("Au").unwrap();
        assert!((eta[0] - 0.143036).abs() < 1e-5 && (k[2] - 1.60336).abs() < 1e-5);
        assert!(super::named_conductor("Unobtainium").is_none());
        assert!(super::conductor_names().len() > 30);
    }
}
