//! `blendbsdf` with delta lobes, checked by linearity: a scene whose only reflector is a flat
//! floor sees the floor's BSDF once per path, so its image is linear in the blend weight, and
//! the w = 0.5 image must be the mean of the w = 0 and w = 1 images. (Mitsuba 3.9.1 fails
//! this: it weights a sampled delta lobe of a blend by the mixture's eval/pdf; with the
//! floor below it renders 0.66% too bright at w = 0.5, so these blends are not compared with
//! Mitsuba; reference/scenes/blend.xml compares blends without delta lobes.)

mod common;
use common::*;

const SCENE: &str = r#"<scene version="3.0.0">
    <default name="w" value="0.5"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 2, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="1024"/><integer name="seed" value="3"/></sampler>
        <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/><rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.4, 0.45, 0.5"/></emitter>
    <emitter type="directional"><vector name="direction" x="-0.3" y="-1" z="-0.2"/><rgb name="irradiance" value="2"/></emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="10"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="blendbsdf">
            <float name="weight" value="$w"/>
            <bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.1, 0.2, 0.5"/></bsdf>
            <bsdf type="mask"><float name="opacity" value="0.7"/><bsdf type="conductor"><string name="material" value="Cu"/></bsdf></bsdf>
        </bsdf>
    </shape>
</scene>"#;

#[test]
fn blends_with_delta_lobes_are_linear_in_the_weight() {
    let mean = |w: &str| {
        let (_, out) = run(desc_from_xml(SCENE, &[("w", w.to_string())]), None);
        assert_eq!(out.stats.nonfinite, 0);
        (0..3).map(|c| image_mean(&out, c)).collect::<Vec<_>>()
    };
    let (m0, m1, mh) = (mean("0"), mean("1"), mean("0.5"));
    for c in 0..3 {
        let expect = 0.5 * (m0[c].0 + m1[c].0);
        // Independent renders (different weights give different paths): the SE of the
        // difference combines all three; 4 SE.
        let se = (mh[c].1.powi(2) + 0.25 * (m0[c].1.powi(2) + m1[c].1.powi(2))).sqrt();
        assert!((mh[c].0 - expect).abs() < 4.0 * se, "channel {c}: w = 0.5 gives {} vs {expect} ± {se}", mh[c].0);
        // Not trivially equal: the two halves differ.
        assert!((m0[c].0 - m1[c].0).abs() > 10.0 * se, "channel {c}: the halves look alike");
    }
}

#[test]
fn decisions_at_hits_keep_a_blends_choice_for_every_copy() {
    // With `at=hit` EARS decides at the floor after the blend has chosen its half (only the
    // plastic half has a smooth lobe, so only it is decided at). Every copy of a split must go
    // on with that half: were a copy to choose again, a split at the plastic half would send
    // (n − 1)/n of its weight through the mixture, and the image would lean toward the
    // conductor half (which differs by more than 10 SE, as the test above checks). The
    // learned render (f-scale=4 so that it splits often) must match the classic one within 4
    // standard errors of their difference.
    use roulette::integrator::termination::learned::LearnedSpec;
    use roulette::integrator::PathIntegrator;
    use roulette::render::learned::{render_learned, LearnedBudget};
    use roulette::scene::Scene;
    use std::sync::atomic::AtomicBool;
    let desc = desc_from_xml(SCENE, &[("w", "0.5".to_string())]);
    let s = settings_of(&desc);
    let scene = Scene::new(desc);
    let classic = render_scene(&scene, &PathIntegrator::new(s.clone()), 1024, 3, None);
    let spec: LearnedSpec = "ears,at=hit,f-scale=4,split-at=200,valid-at=400,combine=spp".parse().unwrap();
    let r = render_learned(&scene, &s, &spec, LearnedBudget::Spp(1024), 7, None, &AtomicBool::new(false), &|_| {});
    assert_eq!(r.output.stats.nonfinite, 0);
    if roulette::integrator::PATH_STATS {
        assert!(r.output.stats.splits > 10_000, "too few splits to test: {}", r.output.stats.splits);
    }
    for c in 0..3 {
        let (a, sa) = image_mean(&classic, c);
        let (b, sb) = image_mean(&r.output, c);
        let se = (sa * sa + sb * sb).sqrt();
        assert!((a - b).abs() < 4.0 * se, "channel {c}: learned {b} vs classic {a} ± {se}");
    }
}
