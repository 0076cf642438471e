<?xml version="1.0" encoding="utf-8"?>
<!-- Glass and mirror: a smooth BK7 glass sphere and a perfect mirror sphere in a grey room lit
     by a square light under the ceiling. The caustic under the glass sphere is reached only by
     paths that pass through the glass (specular chains), so it shows how roulette and Fresnel
     splitting (the dielectric option "split") treat such paths. Override with -D name=value. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <default name="max_depth" value="-1"/>
    <default name="rr_depth" value="5"/>
    <default name="rho" value="0.7"/>
    <default name="le" value="8"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
        <integer name="rr_depth" value="$rr_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 0.1, 0.95" target="0, -0.45, 0" up="0, 1, 0"/>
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
    <shape type="sphere">
        <point name="center" value="-0.4, -0.65, -0.3"/>
        <float name="radius" value="0.35"/>
        <bsdf type="dielectric">
            <string name="int_ior" value="bk7"/>
            <string name="ext_ior" value="air"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" value="0.45, -0.7, -0.45"/>
        <float name="radius" value="0.3"/>
        <bsdf type="conductor">
            <string name="material" value="none"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.25"/>
            <rotate x="1" angle="90"/>
            <translate value="-0.2, 0.99, -0.3"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="$le"/>
        </emitter>
    </shape>
</scene>
