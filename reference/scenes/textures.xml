<scene version="3.0.0">
    <!-- Textures for the Mitsuba agreement test (tests/mitsuba_plugins.rs): an sRGB PNG with
         nearest filtering and a to_uv scale on the floor (rectangle uv), a JPEG with bilinear
         filtering on a sphere (sphere uv), a checkerboard specular_reflectance and a raw grey
         PNG roughness on a rough conductor, a mirrored PNG under a rough plastic, and a
         two-sided cube with a different texture on each side. Images by
         reference/make_texture_images.py. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0.5, 3, 6.5" target="0, 0.4, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.4, 0.42, 0.5"/></emitter>
    <emitter type="directional">
        <vector name="direction" x="-0.3" y="-1" z="-0.6"/>
        <rgb name="irradiance" value="2.5, 2.4, 2.2"/>
    </emitter>
    <texture type="bitmap" id="blocks">
        <string name="filename" value="tex-blocks.png"/>
        <string name="filter_type" value="nearest"/>
    </texture>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="tex-blocks.png"/>
                <string name="filter_type" value="nearest"/>
                <transform name="to_uv"><scale x="2" y="3"/><translate x="0.1" y="0"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.6" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance"><string name="filename" value="tex-gradient.jpg"/></texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor">
            <string name="material" value="Au"/>
            <string name="distribution" value="ggx"/>
            <texture type="checkerboard" name="specular_reflectance">
                <rgb name="color0" value="1, 1, 1"/><rgb name="color1" value="0.3, 0.6, 0.9"/>
                <transform name="to_uv"><scale x="8" y="4"/></transform>
            </texture>
            <texture type="bitmap" name="alpha">
                <string name="filename" value="tex-roughness.png"/><boolean name="raw" value="true"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.6" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughplastic">
            <float name="alpha" value="0.2"/>
            <texture type="bitmap" name="diffuse_reflectance">
                <string name="filename" value="tex-blocks.png"/><string name="wrap_mode" value="mirror"/>
                <transform name="to_uv"><scale x="3" y="2"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale value="0.45"/><rotate y="1" angle="30"/><translate x="0.3" y="0.45" z="1.8"/></transform>
        <bsdf type="twosided">
            <bsdf type="diffuse"><ref name="reflectance" id="blocks"/></bsdf>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.7, 0.2"/></bsdf>
        </bsdf>
    </shape>
</scene>
