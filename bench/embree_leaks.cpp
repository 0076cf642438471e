// How often a ray leaves a closed box through Embree 3, with and without its robust mode
// (roulette's `--accel embree` and `--accel embree-fast`): a box [-1, 1]³ of 6 × 2 × n²
// triangles (each face an n × n grid, its inner vertices jittered in the plane, so edges run
// in every direction), rays from random points inside, aimed at random points on the
// triangles' edges, at their vertices, or in random directions. A ray that finds no wall
// (rtcIntersect1), or that rtcOccluded1 says is not blocked, has leaked.
//
//     g++ -O2 bench/embree_leaks.cpp -o /tmp/embree_leaks -lembree3
//     for n in 12 128 1024; do /tmp/embree_leaks $n; done
#include <embree3/rtcore.h>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

int main(int argc, char** argv) {
    const int n = argc > 1 ? atoi(argv[1]) : 12;
    const long rays = argc > 2 ? atol(argv[2]) : 2000000;
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> U(0.f, 1.f);
    std::vector<float> v;
    std::vector<unsigned> idx;
    for (int face = 0; face < 6; face++) {
        const int axis = face / 2;
        const float side = face % 2 ? 1.f : -1.f;
        const unsigned base = v.size() / 3;
        for (int i = 0; i <= n; i++)
            for (int j = 0; j <= n; j++) {
                // Inner vertices only: the border's lie on the next face's border too.
                const bool inner = i > 0 && i < n && j > 0 && j < n;
                const float ji = inner ? (U(rng) - 0.5f) * 0.8f : 0.f, jj = inner ? (U(rng) - 0.5f) * 0.8f : 0.f;
                float p[3];
                p[axis] = side;
                p[(axis + 1) % 3] = 2.f * (i + ji) / n - 1.f;
                p[(axis + 2) % 3] = 2.f * (j + jj) / n - 1.f;
                v.insert(v.end(), p, p + 3);
            }
        auto at = [&](int i, int j) { return base + unsigned(i * (n + 1) + j); };
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++)
                idx.insert(idx.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
    const size_t ntri = idx.size() / 3;
    RTCDevice dev = rtcNewDevice(nullptr);
    for (int robust = 1; robust >= 0; robust--) {
        RTCScene sc = rtcNewScene(dev);
        rtcSetSceneFlags(sc, robust ? RTC_SCENE_FLAG_ROBUST : RTC_SCENE_FLAG_NONE);
        rtcSetSceneBuildQuality(sc, RTC_BUILD_QUALITY_MEDIUM);
        RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
        float* vb = (float*)rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, v.size() / 3);
        std::copy(v.begin(), v.end(), vb);
        unsigned* ib = (unsigned*)rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, ntri);
        std::copy(idx.begin(), idx.end(), ib);
        rtcCommitGeometry(g);
        rtcAttachGeometry(sc, g);
        rtcReleaseGeometry(g);
        rtcCommitScene(sc);
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        const char* modes[3] = {"edges", "vertices", "random"};
        printf("%d triangles, %s:", int(ntri), robust ? "robust (embree)" : "not robust (embree-fast)");
        for (int mode = 0; mode < 3; mode++) {
            long leaks = 0;
            for (long k = 0; k < rays; k++) {
                float o[3] = {U(rng) * 1.8f - 0.9f, U(rng) * 1.8f - 0.9f, U(rng) * 1.8f - 0.9f};
                const size_t t = std::min(ntri - 1, size_t(U(rng) * ntri));
                const int e = std::min(2, int(U(rng) * 3));
                const float* a = &v[3 * idx[3 * t + e]];
                const float* b = &v[3 * idx[3 * t + (e + 1) % 3]];
                const float w = mode == 1 ? 0.f : 0.01f + 0.98f * U(rng);
                float d[3];
                for (int c = 0; c < 3; c++) d[c] = mode == 2 ? U(rng) - 0.5f : a[c] + w * (b[c] - a[c]) - o[c];
                RTCRayHit rh;
                rh.ray.org_x = o[0], rh.ray.org_y = o[1], rh.ray.org_z = o[2], rh.ray.tnear = 0.f;
                rh.ray.dir_x = d[0], rh.ray.dir_y = d[1], rh.ray.dir_z = d[2], rh.ray.time = 0.f;
                rh.ray.tfar = INFINITY, rh.ray.mask = ~0u, rh.ray.id = 0, rh.ray.flags = 0;
                rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                RTCRay r = rh.ray;
                rtcIntersect1(sc, &ctx, &rh);
                rtcOccluded1(sc, &ctx, &r);
                leaks += rh.hit.geomID == RTC_INVALID_GEOMETRY_ID || r.tfar != -INFINITY;
            }
            printf("  %s %ld of %ld (%.2e)", modes[mode], leaks, rays, double(leaks) / rays);
        }
        printf("\n");
        rtcReleaseScene(sc);
    }
    rtcReleaseDevice(dev);
}
