<scene version="3.0.0">
    <!-- Spot lights with a projected texture (tests/mitsuba_plugins.rs): a bitmap through a
         tilted spot and a scaled checkerboard through a second one, on a diffuse floor and
         wall. No sky: with a dim one (radiance 0.02) the means agreed too, but roulette's
         power-proportional choice of light picks the spots less often than Mitsuba's uniform
         choice, so its image was 2.4× noisier there and its rare bright samples made the
         per-pixel variances of a single render too uneven for the block z-test (over 8
         independent runs of each: block mean z² 1.33, max |z| 4.0). -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 3.5, 5" target="0, 0.3, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><translate z="-2.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="-1, 3, 1.5" target="-0.6, 0, -0.3" up="0, 0, -1"/></transform>
        <rgb name="intensity" value="12"/>
        <float name="cutoff_angle" value="32"/>
        <float name="beam_width" value="24"/>
        <texture type="bitmap" name="texture">
            <string name="filename" value="tex-blocks.png"/>
        </texture>
    </emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="1.5, 2.5, 1" target="1.2, 0.8, -2.5" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="10"/>
        <float name="cutoff_angle" value="25"/>
        <texture type="checkerboard" name="texture">
            <rgb name="color0" value="0.9, 0.3, 0.1"/>
            <rgb name="color1" value="0.1, 0.4, 0.9"/>
            <transform name="to_uv"><scale x="4" y="3"/></transform>
        </texture>
    </emitter>
</scene>
