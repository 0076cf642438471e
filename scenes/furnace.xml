<?xml version="1.0" encoding="utf-8"?>
<!-- Furnace A of docs/path-termination.md: the camera inside a closed diffuse sphere whose
     whole inner wall emits Le. Exact radiance everywhere: Le / (1 - rho); with a cutoff
     after N scattering events: Le (1 - rho^(N+1)) / (1 - rho). -->
<scene version="3.0.0">
    <default name="spp" value="256"/>
    <default name="res" value="16"/>
    <default name="rho" value="0.8"/>
    <default name="le" value="1"/>
    <default name="max_depth" value="-1"/>
    <default name="rr_depth" value="5"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
        <integer name="rr_depth" value="$rr_depth"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world">
            <lookat origin="0.1, 0.2, 0.05" target="1, 0.3, 0.2" up="0, 0, 1"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="sphere">
        <float name="radius" value="1"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="$rho"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="$le"/></emitter>
    </shape>
</scene>
