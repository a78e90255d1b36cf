"""Write die_cavity.dxf: a multi-corner die-cavity channel after Schmid & Klein (1995).

The original drawing is not available; the dimensions are chosen (configs/geometry/README.md):
a channel 15 mm wide, entered through a 15 mm gate at the bottom of a 60 mm riser, turned right
by a circular bend, along a 70 mm run, down through a sharp corner, right by a second bend and
into a 30 mm dead end. Millimetres ($INSUNITS = 4); the gate is a LINE on layer GATE, the rest
of the closed outline LINEs and ARCs on layer WALL.

Run: python configs/geometry/make_die_cavity.py
"""

from pathlib import Path

import ezdxf

WIDTH = 15.0  # channel width [mm]
INNER_R, OUTER_R = 15.0, 30.0  # bend radii of the inner and outer walls [mm]


def build(doc) -> None:
    msp = doc.modelspace()
    wall = {"layer": "WALL"}
    # counter-clockwise round the channel, starting with the gate
    msp.add_line((0, 0), (WIDTH, 0), dxfattribs={"layer": "GATE"})
    msp.add_line((15, 0), (15, 60), dxfattribs=wall)
    msp.add_arc((30, 60), INNER_R, 90, 180, dxfattribs=wall)  # bend 1, inner wall
    msp.add_line((30, 75), (100, 75), dxfattribs=wall)
    msp.add_line((100, 75), (100, 30), dxfattribs=wall)
    msp.add_arc((130, 30), OUTER_R, 180, 270, dxfattribs=wall)  # bend 2, outer wall
    msp.add_line((130, 0), (160, 0), dxfattribs=wall)
    msp.add_line((160, 0), (160, 15), dxfattribs=wall)
    msp.add_line((160, 15), (130, 15), dxfattribs=wall)
    msp.add_arc((130, 30), INNER_R, 180, 270, dxfattribs=wall)  # bend 2, inner wall
    msp.add_line((115, 30), (115, 90), dxfattribs=wall)
    msp.add_line((115, 90), (30, 90), dxfattribs=wall)
    msp.add_arc((30, 60), OUTER_R, 90, 180, dxfattribs=wall)  # bend 1, outer wall
    msp.add_line((0, 60), (0, 0), dxfattribs=wall)


def main() -> Path:
    doc = ezdxf.new("R2000", setup=False)
    doc.header["$INSUNITS"] = 4  # millimetres
    doc.header["$MEASUREMENT"] = 1  # metric
    doc.layers.add("WALL", color=7)
    doc.layers.add("GATE", color=1)
    build(doc)
    out = Path(__file__).with_name("die_cavity.dxf")
    doc.saveas(out)
    return out


if __name__ == "__main__":
    print(main())
