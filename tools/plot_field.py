"""Draws `emsus magnet field --csv` (x_mm,b_t on stdin) as a PNG line chart: docs/magnet-field.png.

Uses Pillow, which the pinned rerun-sdk brings into the tools' virtual environment
(tools/rerun-cli.sh); run through tools/field-picture.sh.
"""
import csv
import sys

from PIL import Image, ImageDraw

W, H, M = 1000, 480, 70
rows = [(float(r["x_mm"]), float(r["b_t"]) * 1e3) for r in csv.DictReader(sys.stdin)]
xs, ys = [x for x, _ in rows], [y for _, y in rows]
x0, x1 = min(xs), max(xs)
y0, y1 = min(min(ys), 0.0) - 20, max(ys) + 40


def px(x, y):
    return (M + (x - x0) / (x1 - x0) * (W - 2 * M), H - M - (y - y0) / (y1 - y0) * (H - 2 * M))


img = Image.new("RGB", (W, H), "white")
d = ImageDraw.Draw(img)
# Axes, a zero line and grid lines every 100 mT and at each ring centre (15.5 mm pitch).
d.rectangle([M, M, W - M, H - M], outline="black")
for mt in range(int(y0 // 100 + 1) * 100, int(y1) + 1, 100):
    d.line([px(x0, mt), px(x1, mt)], fill=(225, 225, 225) if mt else (120, 120, 120))
    d.text((8, px(x0, mt)[1] - 6), f"{mt} mT", fill="black")
for j in range(6):
    x = j * 15.5
    d.line([px(x, y0), px(x, y1)], fill=(235, 235, 250))
    d.text((px(x, y0)[0] - 14, H - M + 8), f"{x:.1f}", fill="black")
d.line([px(x, y) for x, y in rows], fill=(200, 40, 40), width=3)
d.text((M, 20), sys.argv[1] if len(sys.argv) > 1 else "B_y along the air gap", fill="black")
d.text((W // 2 - 60, H - 28), "axial position x (mm), ring centres", fill="black")
img.save(sys.argv[2] if len(sys.argv) > 2 else "docs/magnet-field.png")
