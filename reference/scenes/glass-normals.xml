<scene version="3.0.0">
    <!-- Smooth glass with shading normals far from the faces (tests/mitsuba_plugins.rs): an
         8-vertex cube whose vertex normals point to its corners (54.7° off every face), so
         that refraction follows the interpolated normal, not the face, and rays often leave
         on the side the geometric normal does not expect; under an area light and a
         dim sky, on a diffuse floor. The light is large: with a small bright one (0.6 wide,
         radiance 30) the image means agreed as well (1.2 SE), but the caustic's fireflies
         made 256-spp block means too heavy-tailed for the block z-test (2.9% beyond 3σ;
         the run-to-run spread of 8×8 blocks over 16 runs gave mean z² 0.98). -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"><integer name="max_depth" value="12"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="35"/>
        <transform name="to_world"><lookat origin="3, 4, 6" target="0, 0.6, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.05"/></emitter>
    <shape type="rectangle"><transform name="to_world"><scale value="1.5"/><rotate x="1" angle="90"/><translate x="1" y="4" z="0.5"/></transform><emitter type="area"><rgb name="radiance" value="5"/></emitter></shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
    </shape>
    <shape type="obj">
        <string name="filename" value="smooth-cube.obj"/>
        <transform name="to_world"><translate y="1.01"/></transform>
        <bsdf type="dielectric"/>
    </shape>
</scene>
