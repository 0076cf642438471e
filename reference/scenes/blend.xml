<scene version="3.0.0">
    <!-- blendbsdf for the Mitsuba agreement test (tests/mitsuba_plugins.rs): a constant 0.3 blend
         of a diffuse and a rough conductor on a sphere, a bitmap-weighted blend of a rough plastic
         and a two-sided diffuse on the floor, and a blend of two masks (different opacities) on
         a card, under a sun and a sky. No delta lobes: Mitsuba 3.9.1's blendbsdf weights a
         sampled delta lobe by the mixture's eval/pdf (the other half's value in the mirror
         direction), which is biased; tests/blend.rs checks roulette's blends with delta lobes
         by linearity instead. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0.4, 2.8, 6" target="0, 0.6, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.35, 0.38, 0.45"/></emitter>
    <emitter type="directional">
        <vector name="direction" x="-0.4" y="-1" z="-0.4"/>
        <rgb name="irradiance" value="2.5, 2.4, 2.2"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="blendbsdf">
            <texture type="bitmap" name="weight">
                <string name="filename" value="tex-roughness.png"/><boolean name="raw" value="true"/>
                <string name="filter_type" value="nearest"/>
                <transform name="to_uv"><scale x="3" y="3"/></transform>
            </texture>
            <bsdf type="roughplastic"><rgb name="diffuse_reflectance" value="0.1, 0.2, 0.5"/><float name="alpha" value="0.15"/></bsdf>
            <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.7, 0.4"/></bsdf></bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-0.9" y="0.8" z="0"/><float name="radius" value="0.8"/>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.3"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.2, 0.2"/></bsdf>
            <bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.2"/></bsdf>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.7" y="0.6"/><rotate y="1" angle="-25"/><translate x="1.2" y="0.7" z="0.5"/></transform>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.6"/>
            <bsdf type="mask"><float name="opacity" value="0.8"/><bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.6, 0.2"/></bsdf></bsdf></bsdf>
            <bsdf type="mask"><float name="opacity" value="0.2"/><bsdf type="twosided"><bsdf type="diffuse"/></bsdf></bsdf>
        </bsdf>
    </shape>
</scene>
