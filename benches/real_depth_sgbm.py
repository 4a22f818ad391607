# OpenCV's StereoSGBM (MODE_SGBM_3WAY) on rectified pairs, for `fisheye-stereo bench
# --real-depth` (cli/src/commands/bench.rs runs this text with `python3 -c`): DIR DISPARITIES →
# for every DIR/NAME_left.png with its DIR/NAME_right.png, DIR/NAME_opencv.pfm (x_L − x_R in
# pixels, inf where OpenCV has none); prints OpenCV's version. The settings are the demo's
# (7×7 block, P1 = 8·49, P2 = 32·49, disp12MaxDiff 1, OpenCV's defaults otherwise).
import glob, os, sys
import cv2, numpy as np

folder, disparities = sys.argv[1], int(sys.argv[2])
sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=disparities, blockSize=7, P1=8 * 49, P2=32 * 49,
                             disp12MaxDiff=1, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
for left in sorted(glob.glob(os.path.join(folder, "*_left.png"))):
    name = left[: -len("_left.png")]
    l = cv2.imread(left, cv2.IMREAD_GRAYSCALE)
    r = cv2.imread(name + "_right.png", cv2.IMREAD_GRAYSCALE)
    d = sgbm.compute(l, r).astype(np.float32) / 16.0
    d[d < 0] = np.inf
    h, w = d.shape
    with open(name + "_opencv.pfm", "wb") as f:
        # PFM: rows bottom to top, little-endian
        f.write(b"Pf\n%d %d\n-1.0\n" % (w, h))
        f.write(np.ascontiguousarray(d[::-1]).astype("<f4").tobytes())
print(cv2.__version__)
