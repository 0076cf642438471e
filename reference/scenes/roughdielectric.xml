<scene version="3.0.0">
    <!-- Rough dielectrics and masks for the Mitsuba agreement test (tests/mitsuba_plugins.rs):
         a GGX rough glass sphere with a tinted transmittance, a Beckmann one sampled without
         visible normals, an anisotropic rough slab (a cube, lifted off the floor: coplanar faces are ambiguous; α_v = 0.12, not sharper: the sun's caustics through a sharper lobe make
         block means too heavy-tailed for a z-test) of a lower index, and a leaf-like
         mask (bitmap opacity over a two-sided diffuse) in front, on a checkerboard floor under
         a sky and a sun. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"><integer name="max_depth" value="24"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="42"/>
        <transform name="to_world"><lookat origin="0.3, 2.6, 6.5" target="0, 0.6, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.5, 0.55, 0.65"/></emitter>
    <emitter type="directional">
        <vector name="direction" x="0.35" y="-1" z="-0.5"/>
        <rgb name="irradiance" value="3, 2.8, 2.4"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.7, 0.7, 0.65"/><rgb name="color1" value="0.15, 0.2, 0.3"/>
                <transform name="to_uv"><scale x="10" y="10"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.6" y="0.75" z="0"/><float name="radius" value="0.75"/>
        <bsdf type="roughdielectric">
            <string name="distribution" value="ggx"/><float name="alpha" value="0.2"/>
            <rgb name="specular_transmittance" value="0.9, 0.7, 0.5"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.75" z="0"/><float name="radius" value="0.75"/>
        <bsdf type="roughdielectric">
            <float name="alpha" value="0.08"/><boolean name="sample_visible" value="false"/>
            <float name="int_ior" value="1.7"/>
        </bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.6" y="0.7" z="0.35"/><rotate y="1" angle="-25"/><translate x="1.6" y="0.75" z="0"/></transform>
        <bsdf type="roughdielectric">
            <float name="alpha_u" value="0.35"/><float name="alpha_v" value="0.12"/>
            <string name="int_ior" value="water"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.9" y="0.6"/><rotate y="1" angle="15"/><translate x="0.6" y="0.7" z="2.2"/></transform>
        <bsdf type="mask">
            <texture type="bitmap" name="opacity"><string name="filename" value="tex-blocks.png"/><string name="filter_type" value="nearest"/></texture>
            <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.6, 0.15"/></bsdf></bsdf>
        </bsdf>
    </shape>
</scene>
