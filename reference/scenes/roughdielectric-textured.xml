<scene version="3.0.0">
    <!-- Textured roughness on rough glass for the Mitsuba agreement test
         (tests/mitsuba_plugins.rs): a GGX sphere whose alpha is a raw grey PNG, and a
         Beckmann sphere whose alpha is a checkerboard and whose specular_reflectance is a
         texture, over a textured floor under a sky (no sun: no caustics to make the block
         means heavy-tailed). The checkerboard as a scalar found that Mitsuba 3.9.1's
         checkerboard eval_1 swaps its two colours (src/texture/mod.rs). -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0.5, 3, 6.5" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.8, 0.85, 0.95"/></emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="tex-blocks.png"/>
                <string name="filter_type" value="nearest"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-0.9" y="0.8" z="0"/><float name="radius" value="0.8"/>
        <bsdf type="roughdielectric">
            <string name="distribution" value="ggx"/>
            <texture type="bitmap" name="alpha">
                <string name="filename" value="tex-roughness.png"/>
                <boolean name="raw" value="true"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.1" y="0.55" z="0.2"/><float name="radius" value="0.55"/>
        <bsdf type="roughdielectric">
            <float name="int_ior" value="1.33"/>
            <texture type="checkerboard" name="alpha">
                <rgb name="color0" value="0.05"/><rgb name="color1" value="0.4"/>
                <transform name="to_uv"><scale x="4" y="4"/></transform>
            </texture>
            <texture type="bitmap" name="specular_reflectance"><string name="filename" value="tex-gradient.jpg"/></texture>
        </bsdf>
    </shape>
</scene>
