<scene version="3.0.0">
    <!-- Mitsuba's principled BSDF for the agreement test (tests/mitsuba_plugins.rs): the
         staircase scene's floor (two-sided, textured base colour, metallic 0.745) under
         Mitsuba's defaults on a sphere, a sphere with sheen, clearcoat, specular tint and
         flatness, a rough transmissive one (spec_trans 1: no diffuse lobe), and a metal
         sphere with a textured roughness, under a sun and a dim sky. -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0.5, 3, 6.5" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.35, 0.38, 0.45"/></emitter>
    <emitter type="directional">
        <vector name="direction" x="-0.4" y="-1" z="-0.5"/>
        <rgb name="irradiance" value="2.8, 2.6, 2.4"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="twosided">
            <bsdf type="principled">
                <texture type="bitmap" name="base_color">
                    <string name="filename" value="tex-blocks.png"/>
                    <string name="filter_type" value="nearest"/>
                </texture>
                <float name="spec_tint" value="0"/>
                <float name="spec_trans" value="0"/>
                <float name="metallic" value="0.745455"/>
                <float name="roughness" value="0.5"/>
                <float name="sheen_tint" value="0.5"/>
                <float name="clearcoat_gloss" value="0.173205"/>
                <float name="specular" value="0.5"/>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.7" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="principled"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="principled">
            <rgb name="base_color" value="0.2, 0.6, 0.9"/>
            <float name="roughness" value="0.4"/>
            <float name="sheen" value="0.7"/>
            <float name="sheen_tint" value="0.5"/>
            <float name="clearcoat" value="0.8"/>
            <float name="clearcoat_gloss" value="0.6"/>
            <float name="spec_tint" value="0.5"/>
            <float name="flatness" value="0.3"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.7" y="0.7" z="0"/><float name="radius" value="0.7"/>
        <bsdf type="principled">
            <rgb name="base_color" value="0.9, 0.8, 0.7"/>
            <float name="spec_trans" value="1"/>
            <float name="eta" value="1.5"/>
            <float name="roughness" value="0.25"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.9" y="0.35" z="1.5"/><float name="radius" value="0.35"/>
        <bsdf type="principled">
            <rgb name="base_color" value="0.9, 0.6, 0.3"/>
            <float name="metallic" value="1"/>
            <texture type="bitmap" name="roughness">
                <string name="filename" value="tex-roughness.png"/>
                <boolean name="raw" value="true"/>
            </texture>
        </bsdf>
    </shape>
</scene>
