<scene version="3.0.0">
    <!-- A known discrepancy (README, known limits): a diffuse floor under a rectangle light seen from
         above. At res=16, 65536 spp the centre 2x2 pixels are 0.32463 in roulette, 0.32300 in
         Mitsuba 3.9.1 and 0.32308 by direct quadrature of the irradiance: roulette is 0.5% too bright. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 6, 0" target="0, 0, 0" up="0, 0, -1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.8"/><rotate x="1" angle="90"/><translate y="3.5" z="1"/></transform>
        <emitter type="area"><rgb name="radiance" value="12"/></emitter>
    </shape>
    <!-- floor -->
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"/>
    </shape>
    
    
    
    
    
</scene>
