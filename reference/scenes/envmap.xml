<scene version="3.0.0">
    <!-- An image environment for the Mitsuba agreement test (tests/mitsuba_plugins.rs): a
         48×24 map with a small bright sun and a dark band, rotated and scaled, seen directly,
         in a mirror, on a rough metal and on diffuse surfaces. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 1.6, 6" target="0, 0.6, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="envmap">
        <string name="filename" value="envmap-test.exr"/>
        <float name="scale" value="1.5"/>
        <transform name="to_world"><rotate y="1" angle="70"/><rotate x="1" angle="10"/></transform>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.5" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.7, 0.6"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="conductor"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.5" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor"><string name="material" value="Cu"/><float name="alpha" value="0.25"/></bsdf>
    </shape>
</scene>
