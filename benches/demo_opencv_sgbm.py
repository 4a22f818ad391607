# OpenCV's StereoSGBM (MODE_SGBM_3WAY) on a rectified pair, as `fisheye-stereo demo` times it
# (src/cli/demo.rs runs this text with `python3 -c`): LEFT RIGHT DISPARITIES THREADS → the
# median of 5 computes in ms and OpenCV's version.
import sys, time, cv2
l, r = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE), cv2.imread(sys.argv[2], cv2.IMREAD_GRAYSCALE)
cv2.setNumThreads(int(sys.argv[4]))
s = cv2.StereoSGBM_create(minDisparity=0, numDisparities=int(sys.argv[3]), blockSize=7, P1=8 * 49, P2=32 * 49,
                          disp12MaxDiff=1, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
s.compute(l, r)
t = []
for _ in range(5):
    a = time.perf_counter()
    s.compute(l, r)
    t.append(time.perf_counter() - a)
print(sorted(t)[2] * 1e3, cv2.__version__)
