<scene version="3.0.0">
    <!-- Rough conductors for the Mitsuba agreement test (tests/mitsuba_plugins.rs): Beckmann
         and GGX, visible and all-normal sampling, a named metal, explicit eta/k, an anisotropic
         plate (axis-aligned, so both renderers' tangent frames agree), a two-sided plate. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 2.2, 6.5" target="0, 0.6, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.15"/></emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.8"/><rotate x="1" angle="90"/><translate y="3.5" z="1"/></transform>
        <emitter type="area"><rgb name="radiance" value="12"/></emitter>
    </shape>
    <!-- floor: anisotropic GGX, tangent along world x -->
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha_u" value="0.35"/><float name="alpha_v" value="0.05"/>
            <rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.45, 2.1"/>
        </bsdf>
    </shape>
    <!-- back wall: diffuse -->
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><translate z="-2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.5"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.6" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.2"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/><float name="alpha" value="0.08"/>
            <string name="material" value="Cu"/><boolean name="sample_visible" value="false"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.6" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor">
            <float name="alpha" value="0.5"/><rgb name="specular_reflectance" value="0.9, 0.8, 0.7"/>
        </bsdf>
    </shape>
    <!-- a two-sided rough plate seen from behind -->
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.5" y="0.4"/><rotate y="1" angle="200"/><translate x="0.8" y="1.9" z="0.8"/></transform>
        <bsdf type="twosided"><bsdf type="roughconductor"><string name="material" value="Al"/>
            <string name="distribution" value="ggx"/><float name="alpha" value="0.3"/></bsdf></bsdf>
    </shape>
</scene>
