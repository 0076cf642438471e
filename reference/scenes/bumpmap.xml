<scene version="3.0.0">
    <!-- Bump maps for the Mitsuba agreement test (tests/mitsuba_plugins.rs): a raw height
         field (reference/make_texture_images.py) with bilinear filtering under a diffuse floor
         tiled by to_uv (rectangle derivatives), under a rough conductor on a sphere (sphere
         derivatives) with a scale, and an OBJ-free two-sided plastic card, lit by a sun and a
         sky. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0.5, 3, 6" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.3, 0.33, 0.4"/></emitter>
    <emitter type="directional">
        <vector name="direction" x="-0.6" y="-0.7" z="-0.3"/>
        <rgb name="irradiance" value="3, 2.9, 2.6"/>
    </emitter>
    <texture type="bitmap" id="height">
        <string name="filename" value="tex-height.png"/><boolean name="raw" value="true"/>
    </texture>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="bumpmap">
            <texture type="bitmap" name="bump">
                <string name="filename" value="tex-height.png"/><boolean name="raw" value="true"/>
                <transform name="to_uv"><scale x="4" y="4"/></transform>
            </texture>
            <float name="scale" value="0.3"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.2" y="0.8" z="0"/><float name="radius" value="0.8"/>
        <bsdf type="bumpmap">
            <ref id="height"/>
            <float name="scale" value="0.4"/>
            <bsdf type="roughconductor"><string name="material" value="Ag"/><float name="alpha" value="0.15"/></bsdf>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.8" y="0.6"/><rotate x="1" angle="-30"/><rotate y="1" angle="-20"/><translate x="1.2" y="0.8" z="0.2"/></transform>
        <bsdf type="bumpmap">
            <ref id="height"/>
            <float name="scale" value="0.1"/>
            <bsdf type="twosided"><bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.1, 0.3, 0.6"/></bsdf></bsdf>
        </bsdf>
    </shape>
</scene>
