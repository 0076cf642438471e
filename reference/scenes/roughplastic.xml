<scene version="3.0.0">
    <!-- Rough plastics for the Mitsuba agreement test
         (tests/mitsuba_plugins.rs): Mitsuba's defaults, a coloured nonlinear plastic with a
         named index, a dark glossy one with a tinted specular, under a directional sun and a
         dim sky. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="38"/>
        <transform name="to_world"><lookat origin="0, 2.5, 6.5" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.3, 0.35, 0.45"/></emitter>
    <emitter type="directional">
        <vector name="direction" x="-0.4" y="-1" z="-0.5"/>
        <rgb name="irradiance" value="3, 2.8, 2.5"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.45"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.6" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughplastic"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughplastic">
            <rgb name="diffuse_reflectance" value="0.8, 0.3, 0.1"/><boolean name="nonlinear" value="true"/>
            <string name="int_ior" value="acrylic glass"/><string name="distribution" value="ggx"/>
            <float name="alpha" value="0.3"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.6" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughplastic">
            <rgb name="diffuse_reflectance" value="0.05"/><rgb name="specular_reflectance" value="0.9, 0.8, 1"/>
            <float name="int_ior" value="1.7"/><float name="alpha" value="0.05"/>
            <boolean name="sample_visible" value="false"/>
        </bsdf>
    </shape>
</scene>
