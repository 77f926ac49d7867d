// OpenCV's FAST timed in C++ (no Python objects in the timing): cv::FAST, threshold 20, NMS,
// one thread, on graf1.png tiled to 640x480 and 1920x1080 — the inputs of the `fast_t20`
// benches in crates/stereotype-features/benches/features.rs. Median and minimum of 60 calls.
//
// From Python, FastFeatureDetector.detect also turns every keypoint into a Python object,
// which on this VM costs about as much as the detection (making the 9718 KeyPoint objects of
// the 1080p image from points takes ~11 ms with opencv-python 5.1.0), so this is the
// comparison without that cost. Build and run (Debian: apt-get install g++
// libopencv-features2d-dev libopencv-imgcodecs-dev):
//
//   g++ -O2 -I/usr/include/opencv4 -o /tmp/opencv_fast_bench tools/opencv_fast_bench.cpp \
//       -lopencv_core -lopencv_features2d -lopencv_imgcodecs
//   /tmp/opencv_fast_bench ../shared/data/images/opencv_samples/graf1.png
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>
int main(int argc, char** argv) {
    cv::setNumThreads(1);
    cv::Mat p = cv::imread(argv[1], cv::IMREAD_GRAYSCALE);
    int sizes[2][2] = {{640, 480}, {1920, 1080}};
    for (auto& s : sizes) {
        int w = s[0], h = s[1];
        cv::Mat im(h, w, CV_8U);
        for (int y = 0; y < h; y++)
            for (int x = 0; x < w; x++) im.at<uchar>(y, x) = p.at<uchar>(y % p.rows, x % p.cols);
        std::vector<cv::KeyPoint> kps;
        std::vector<double> ts;
        for (int i = 0; i < 60; i++) {
            auto t0 = std::chrono::steady_clock::now();
            cv::FAST(im, kps, 20, true);
            ts.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        }
        std::sort(ts.begin(), ts.end());
        std::printf("cv::FAST %dx%d: median %.3f ms min %.3f ms (%zu kps)\n", w, h, ts[ts.size() / 2], ts[0], kps.size());
    }
    std::printf("OpenCV %s, threads %d\n", CV_VERSION, cv::getNumThreads());
}
