<?xml version="1.0" encoding="utf-8"?>
<!-- A pool: the grey room of room.xml and glass.xml, its lower fifth filled with water
     under a wavy surface (scenes/pool-water.ply, written by scenes/make_pool.py; a smooth
     dielectric of index 1.333), lit by a square light under the ceiling. Shadow rays do not
     pass the water, so every light that reaches the tiled floor and the walls under it comes
     through the surface by BSDF sampling: the floor's direct light is a caustic, as in the
     "Pool" scene of Rath et al. 2022 (EARS), the scene class where learned splitting gains
     most. Override with -D name=value (`light` is the light's half-width; keep le × light² to
     keep its power). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <default name="max_depth" value="-1"/>
    <default name="rr_depth" value="5"/>
    <default name="rho" value="0.7"/>
    <default name="le" value="10"/>
    <default name="level" value="-0.6"/>
    <default name="light" value="0.2"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
        <integer name="rr_depth" value="$rr_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="65"/>
        <transform name="to_world">
            <lookat origin="0, 0.55, 0.95" target="0, -0.85, -0.2" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="wall">
        <rgb name="reflectance" value="$rho"/>
    </bsdf>
    <shape type="cube">
        <boolean name="flip_normals" value="true"/>
        <ref id="wall"/>
    </shape>
    <!-- The pool's tiles, a hair above the room's floor. -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <translate value="0, -0.999, 0"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.35, 0.65, 0.75"/>
        </bsdf>
    </shape>
    <shape type="ply">
        <string name="filename" value="pool-water.ply"/>
        <transform name="to_world">
            <translate value="0, $level, 0"/>
        </transform>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.333"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="$light"/>
            <rotate x="1" angle="90"/>
            <translate value="0.1, 0.99, -0.2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="$le"/>
        </emitter>
    </shape>
</scene>
