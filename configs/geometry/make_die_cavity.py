"""Write die_cavity.dxf: a multi-corner die-cavity channel after Schmid & Klein (1995).

The original drawing is not available; the dimensions are chosen (configs/geometry/README.md):
a meandering channel 15 mm wide, entered through a 15 mm gate at the bottom of a 75 mm riser,
turned right by a circular bend into a 130 mm top run, down through a sharp corner, left by a
second bend along a 100 mm middle run, down through a sharp corner, right again through a
sharp corner along a 130 mm bottom run into its dead end. Millimetres ($INSUNITS = 4); the gate
is a LINE on layer GATE, the rest of the closed outline LINEs and ARCs on layer WALL.

Run: python configs/geometry/make_die_cavity.py
"""

from pathlib import Path

import ezdxf

WIDTH = 15.0  # channel width [mm]
INNER_R, OUTER_R = 15.0, 30.0  # bend radii of the inner and outer walls [mm]
BEND_1 = (30.0, 75.0)  # centre of the bend from the riser into the top run [mm]
BEND_2 = (130.0, 70.0)  # centre of the bend from the right leg into the middle run [mm]


def build(doc) -> None:
    msp = doc.modelspace()
    wall = {"layer": "WALL"}
    # counter-clockwise round the channel, starting with the gate
    msp.add_line((0, 0), (WIDTH, 0), dxfattribs={"layer": "GATE"})
    msp.add_line((15, 0), (15, 75), dxfattribs=wall)  # riser, right wall
    msp.add_arc(BEND_1, INNER_R, 90, 180, dxfattribs=wall)  # bend 1, inner wall
    msp.add_line((30, 90), (145, 90), dxfattribs=wall)  # top run, lower wall
    msp.add_line((145, 90), (145, 70), dxfattribs=wall)  # right leg, left wall
    msp.add_arc(BEND_2, INNER_R, 270, 360, dxfattribs=wall)  # bend 2, inner wall
    msp.add_line((130, 55), (30, 55), dxfattribs=wall)  # middle run, upper wall
    msp.add_line((30, 55), (30, 0), dxfattribs=wall)  # left leg, left wall
    msp.add_line((30, 0), (160, 0), dxfattribs=wall)  # bottom run, lower wall
    msp.add_line((160, 0), (160, 15), dxfattribs=wall)  # dead end
    msp.add_line((160, 15), (45, 15), dxfattribs=wall)  # bottom run, upper wall
    msp.add_line((45, 15), (45, 40), dxfattribs=wall)  # left leg, right wall
    msp.add_line((45, 40), (130, 40), dxfattribs=wall)  # middle run, lower wall
    msp.add_arc(BEND_2, OUTER_R, 270, 360, dxfattribs=wall)  # bend 2, outer wall
    msp.add_line((160, 70), (160, 105), dxfattribs=wall)  # right leg, right wall
    msp.add_line((160, 105), (30, 105), dxfattribs=wall)  # top run, upper wall
    msp.add_arc(BEND_1, OUTER_R, 90, 180, dxfattribs=wall)  # bend 1, outer wall
    msp.add_line((0, 75), (0, 0), dxfattribs=wall)  # riser, left wall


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
