<scene version="3.0.0">
    <!-- Anisotropic roughness on curved and turned surfaces for the Mitsuba agreement test
         (tests/mitsuba_plugins.rs): the lobes are oriented by the shading frame's ∂p/∂u, so
         each renderer must build Mitsuba's frame: a sphere's (along its parallels, in its
         own space: one sphere turned about an oblique axis), a cube's (a mesh with uv, turned)
         and a turned rectangle's. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 2.4, 6.5" target="0, 0.7, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.12, 0.13, 0.16"/></emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.7"/><rotate x="1" angle="90"/><translate x="0.6" y="3.6" z="1.2"/></transform>
        <emitter type="area"><rgb name="radiance" value="14, 13, 11"/></emitter>
    </shape>
    <!-- floor: diffuse -->
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.45"/></bsdf>
    </shape>
    <!-- back wall: a turned rectangle, anisotropic GGX along its own x -->
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate z="1" angle="35"/><translate z="-2"/></transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/><string name="material" value="Al"/>
            <float name="alpha_u" value="0.4"/><float name="alpha_v" value="0.04"/>
        </bsdf>
    </shape>
    <!-- a sphere by centre and radius: GGX, rough along the parallels -->
    <shape type="sphere">
        <point name="center" x="-1.6" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/><string name="material" value="Cu"/>
            <float name="alpha_u" value="0.45"/><float name="alpha_v" value="0.05"/>
        </bsdf>
    </shape>
    <!-- a sphere turned about an oblique axis: Beckmann, rough along the meridians -->
    <shape type="sphere">
        <transform name="to_world"><scale value="0.7"/><rotate x="0.70710678" y="0.70710678" z="0" angle="50"/><translate x="0" y="0.7" z="0"/></transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="beckmann"/><string name="material" value="Au"/>
            <float name="alpha_u" value="0.04"/><float name="alpha_v" value="0.35"/>
        </bsdf>
    </shape>
    <!-- a turned cube (a mesh with uv): GGX without visible-normal sampling -->
    <shape type="cube">
        <transform name="to_world"><scale value="0.5"/><rotate x="0.28221626" y="0.94072087" z="0.18814417" angle="40"/><translate x="1.6" y="0.6" z="0"/></transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/><boolean name="sample_visible" value="false"/>
            <rgb name="specular_reflectance" value="0.9, 0.85, 0.8"/>
            <float name="alpha_u" value="0.5"/><float name="alpha_v" value="0.06"/>
        </bsdf>
    </shape>
</scene>
