"""Small Mitsuba 3 XML scenes of the tests' own (written into a temporary folder), and the assets' path."""
from pathlib import Path

ASSETS = Path(__file__).resolve().parents[3] / ".." / "shared" / "assets" / "mitsuba"
NO_ASSETS = f"the Mitsuba scenes of ../shared/assets/mitsuba are not here ({ASSETS})"

#: an ASCII PLY tetrahedron (4 vertices, 4 faces), no normals
TETRA_PLY = """ply
format ascii 1.0
element vertex 4
property float x
property float y
property float z
element face 4
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
0 1 0
0 0 1
3 0 2 1
3 0 1 3
3 0 3 2
3 1 2 3
"""


def sensor(width=24, height=16, fov=40, axis="x", spp="$spp", extra="") -> str:
    return f"""
    <sensor type="perspective">
        <float name="fov" value="{fov}"/>
        <string name="fov_axis" value="{axis}"/>
        <transform name="to_world"><lookat origin="0, 1, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="{width}"/><integer name="height" value="{height}"/>
            <rfilter type="box"/>
        </film>{extra}
    </sensor>"""


def small_scene(body: str = "", *, integrator='<integrator type="direct"/>', sensor_xml=None) -> str:
    """A diffuse sphere of radius $r over a rectangle floor, a point light, and ``body``."""
    return f"""<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="r" value="0.5"/>
    {integrator}
    {sensor_xml if sensor_xml is not None else sensor()}
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.6, 0.2, 0.1"/></bsdf>
    <shape type="sphere" id="ball">
        <float name="radius" value="$r"/>
        <point name="center" x="0" y="0.5" z="0"/>
        <ref id="red"/>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="3"/></transform>
        <bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.5"/></bsdf>
    </shape>
    <emitter type="point" id="lamp">
        <point name="position" x="1" y="3" z="2"/>
        <rgb name="intensity" value="8"/>
    </emitter>
    {body}
</scene>
"""


def write(folder: Path, name: str, text: str) -> Path:
    f = folder / name
    f.write_text(text)
    return f
