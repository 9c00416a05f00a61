"""Write examples/parking_lot.yaml + .pgm: a small parking lot the project makes itself (ROS map_server format).

24 x 16 m at 0.1 m per pixel: an outer wall, two rows of parked cars with one free bay each, an island
in the lane between them.
Run: python examples/make_parking_lot.py  (the files are committed; this shows how they were made).
"""

import os

import numpy as np
from PIL import Image

RES = 0.1
W, H = 240, 160
here = os.path.dirname(os.path.abspath(__file__))


def block(occ, x0, y0, x1, y1):
    """Mark the rectangle [x0, x1] x [y0, y1] (metres, y up) occupied."""
    occ[int(round(y0 / RES)):int(round(y1 / RES)), int(round(x0 / RES)):int(round(x1 / RES))] = True


def main():
    occ = np.zeros((H, W), dtype=bool)  # row 0 = lowest y
    block(occ, 0, 0, 24, 0.3); block(occ, 0, 15.7, 24, 16); block(occ, 0, 0, 0.3, 16); block(occ, 23.7, 0, 24, 16)
    for k in range(9):  # bottom row of bays, 2.6 m wide, cars 1.9 x 4.4 m; bay 5 free
        x = 3.2 + 2.3 * k
        if k != 5:
            block(occ, x + 0.2, 0.6, x + 2.0, 4.8)
    for k in range(9):  # top row; bay 2 free
        x = 3.2 + 2.3 * k
        if k != 2:
            block(occ, x + 0.2, 11.2, x + 2.0, 15.4)
    block(occ, 9.0, 7.4, 15.0, 8.6)  # an island in the middle
    img = np.where(np.flipud(occ), 0, 254).astype(np.uint8)
    Image.fromarray(img).save(os.path.join(here, "parking_lot.pgm"))
    with open(os.path.join(here, "parking_lot.yaml"), "w") as f:
        f.write("image: parking_lot.pgm\nmode: trinary\nresolution: 0.1\norigin: [0.0, 0.0, 0]\n"
                "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")


if __name__ == "__main__":
    main()
