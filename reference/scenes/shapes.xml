<scene version="3.0.0">
    <!-- Shapes and a spot light for the Mitsuba agreement test (tests/mitsuba_plugins.rs): an
         open cylinder with a rough anisotropic metal (its uv frame orients the roughness), a
         shapegroup of a sphere and a cube instanced three times (one rotated and scaled), a
         serialized mesh (reference/make_serialized_test.py), lit by a spot light with a soft
         edge and a dim sky. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 3.5, 6" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.08, 0.09, 0.12"/></emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="1.5, 5, 2.5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="40, 36, 30"/>
        <float name="cutoff_angle" value="28"/><float name="beam_width" value="16"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.55"/></bsdf>
    </shape>
    <shape type="cylinder">
        <point name="p0" x="-1.6" y="0" z="0"/><point name="p1" x="-1.6" y="1.4" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="twosided"><bsdf type="roughconductor">
            <string name="material" value="Cu"/><string name="distribution" value="ggx"/>
            <float name="alpha_u" value="0.4"/><float name="alpha_v" value="0.15"/>
        </bsdf></bsdf>
    </shape>
    <shape type="shapegroup" id="pair">
        <shape type="sphere">
            <point name="center" x="0" y="0.35" z="0"/><float name="radius" value="0.35"/>
            <bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.7, 0.2, 0.1"/></bsdf>
        </shape>
        <shape type="cube">
            <transform name="to_world"><scale value="0.2"/><translate x="0.6" y="0.2" z="0"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.5, 0.8"/></bsdf>
        </shape>
    </shape>
    <shape type="instance"><ref id="pair"/></shape>
    <shape type="instance"><ref id="pair"/>
        <transform name="to_world"><translate x="0.3" y="0" z="1.5"/></transform>
    </shape>
    <shape type="instance"><ref id="pair"/>
        <transform name="to_world"><scale value="1.5"/><rotate y="1" angle="60"/><translate x="1.5" y="0" z="-0.8"/></transform>
    </shape>
    <shape type="serialized">
        <string name="filename" value="two-shapes.serialized"/><integer name="shape_index" value="0"/>
        <transform name="to_world"><scale value="0.5"/><rotate y="1" angle="-30"/><translate x="-0.4" y="0.5" z="1.8"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.3"/></bsdf></bsdf>
    </shape>
</scene>
