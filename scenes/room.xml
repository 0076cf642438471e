<?xml version="1.0" encoding="utf-8"?>
<!-- A closed room for termination studies: the inside of the cube [-1,1]^3, every wall and the
     sphere on the floor diffuse with albedo $rho, lit by a small square light under the ceiling.
     builtin:white-room is this file with rho = 0.95 (very long paths: energy survives about
     1/(1 - 0.95) = 20 bounces); builtin:dark-room is the same with rho = 0.1 and le = 300 (so
     that both images have a similar brightness). Nothing escapes, so every path ends by
     absorption, roulette or a cutoff. Override with -D name=value. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <default name="max_depth" value="-1"/>
    <default name="rr_depth" value="5"/>
    <default name="rho" value="0.95"/>
    <default name="le" value="3"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
        <integer name="rr_depth" value="$rr_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="75"/>
        <transform name="to_world">
            <lookat origin="0, 0, 0.95" target="0, -0.25, 0" up="0, 1, 0"/>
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

    <!-- The walls: the cube with its normals turned inward (one-sided, seen from inside). -->
    <shape type="cube">
        <boolean name="flip_normals" value="true"/>
        <ref id="wall"/>
    </shape>
    <shape type="sphere">
        <point name="center" value="-0.35, -0.65, -0.3"/>
        <float name="radius" value="0.35"/>
        <ref id="wall"/>
    </shape>
    <!-- Light: a 0.3 x 0.3 square facing down, just under the ceiling; it reflects nothing. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.15"/>
            <rotate x="1" angle="90"/>
            <translate value="0.2, 0.99, -0.2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="$le"/>
        </emitter>
    </shape>
</scene>
