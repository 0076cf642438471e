<scene version="3.0.0">
    <!-- Mitsuba's sdfgrid shape for the agreement test (tests/mitsuba_plugins.rs): a torus
         sampled on a 24³ grid (torus-sdf.vol, written by reference/make_sdf_volume.py) with
         smooth shading normals on a diffuse torus, with analytic normals on a rough metal
         one, and instanced (a shapegroup rotated by its instance) under roughplastic, on a
         floor, lit by a sun and a sky. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="38"/>
        <transform name="to_world"><lookat origin="0, 3.2, 6" target="0, 0.55, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.3, 0.33, 0.4"/></emitter>
    <emitter type="directional">
        <vector name="direction" x="-0.3" y="-1" z="-0.6"/>
        <rgb name="irradiance" value="2.6, 2.5, 2.3"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45"/></bsdf>
    </shape>
    <shape type="sdfgrid">
        <string name="filename" value="torus-sdf.vol"/>
        <transform name="to_world"><scale value="1.6"/><translate x="-2.3" y="-0.1" z="-0.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.35, 0.2"/></bsdf>
    </shape>
    <shape type="sdfgrid">
        <string name="filename" value="torus-sdf.vol"/>
        <string name="normals" value="analytic"/>
        <transform name="to_world"><scale value="1.6"/><translate x="-0.8" y="-0.1" z="0"/></transform>
        <bsdf type="roughconductor">
            <string name="material" value="Au"/>
            <float name="alpha" value="0.15"/>
        </bsdf>
    </shape>
    <shape type="shapegroup" id="group">
        <shape type="sdfgrid">
            <string name="filename" value="torus-sdf.vol"/>
            <bsdf type="roughplastic">
                <rgb name="diffuse_reflectance" value="0.2, 0.5, 0.8"/>
                <float name="alpha" value="0.2"/>
            </bsdf>
        </shape>
    </shape>
    <shape type="instance">
        <ref id="group"/>
        <transform name="to_world">
            <translate x="-0.5" y="-0.5" z="-0.5"/>
            <rotate y="1" angle="50"/>
            <rotate x="1" angle="-25"/>
            <scale value="1.7"/>
            <translate x="1.4" y="0.75" z="0"/>
        </transform>
    </shape>
</scene>
