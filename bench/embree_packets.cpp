// Would a wavefront pay in traversal? Embree's single-ray queries (what roulette uses) against
// its 8-wide packets (what an 8-wide wavefront such as Mitsuba 3's LLVM variant can use) and its
// ray streams, on incoherent rays like a path tracer's secondary rays.
//
// Scene: the inside of a unit box (12 triangles) with a UV sphere of RINGS rings (≈ 2·RINGS²
// triangles) at its centre. Rays: origins uniform in the box outside the sphere, directions
// uniform on the sphere (closest hit); shadow rays from those origins to uniform points on a
// 0.25 × 0.25 patch under the ceiling (any hit, tfar = the distance). The same rays go through
// every API; the counts of hits printed must agree. With a second argument `near`, each run of
// 8 consecutive rays starts within a cube of side 0.01 (what a wavefront's lanes hold after the
// camera rays of 8 neighbouring pixels: nearby origins, directions still random, shadow rays
// all towards the one light).
//
//     g++ -O2 -march=native bench/embree_packets.cpp -o /tmp/embree_packets -lembree3
//     for r in 4 16 64 256 724; do /tmp/embree_packets $r; /tmp/embree_packets $r near; done
//
// One thread; FTZ/DAZ on as in roulette's workers. Each figure is the best of 3 passes over
// 2^21 rays.
#include <embree3/rtcore.h>
#include <pmmintrin.h>
#include <xmmintrin.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

static uint64_t state = 88172645463325252ULL;
static float rnd() {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return float(state >> 40) * (1.0f / 16777216.0f);
}

static double now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Rays {
    std::vector<float> o, d, tfar;
};

static void quad(std::vector<float>& v, std::vector<unsigned>& ix, const float* p) {
    unsigned b = unsigned(v.size() / 3);
    v.insert(v.end(), p, p + 12);
    unsigned t[6] = {b, b + 1, b + 2, b, b + 2, b + 3};
    ix.insert(ix.end(), t, t + 6);
}

int main(int argc, char** argv) {
    int rings = argc > 1 ? atoi(argv[1]) : 16;
    bool near = argc > 2 && std::string(argv[2]) == "near";
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
    std::vector<float> v;
    std::vector<unsigned> ix;
    // The box's six faces.
    for (int axis = 0; axis < 3; axis++)
        for (int side = 0; side < 2; side++) {
            float p[12];
            int a = (axis + 1) % 3, b = (axis + 2) % 3;
            float uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
            for (int k = 0; k < 4; k++) {
                p[k * 3 + axis] = float(side);
                p[k * 3 + a] = uv[k][0];
                p[k * 3 + b] = uv[k][1];
            }
            quad(v, ix, p);
        }
    // The sphere: rings × 2·rings quads.
    const float c = 0.5f, r = 0.3f, pi = 3.14159265f;
    auto at = [&](int i, int j, float* out) {
        float th = pi * i / rings, ph = 2 * pi * j / (2 * rings);
        out[0] = c + r * std::sin(th) * std::cos(ph);
        out[1] = c + r * std::cos(th);
        out[2] = c + r * std::sin(th) * std::sin(ph);
    };
    for (int i = 0; i < rings; i++)
        for (int j = 0; j < 2 * rings; j++) {
            float p[12];
            at(i, j, p);
            at(i + 1, j, p + 3);
            at(i + 1, j + 1, p + 6);
            at(i, j + 1, p + 9);
            quad(v, ix, p);
        }
    size_t ntri = ix.size() / 3;

    RTCDevice dev = rtcNewDevice(nullptr);
    RTCScene scene = rtcNewScene(dev);
    rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float* gv = (float*)rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, v.size() / 3);
    unsigned* gi = (unsigned*)rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, ntri);
    std::copy(v.begin(), v.end(), gv);
    std::copy(ix.begin(), ix.end(), gi);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);

    const int n = 1 << 21;
    Rays closest, shadow;
    for (Rays* rs : {&closest, &shadow}) {
        rs->o.resize(3 * n);
        rs->d.resize(3 * n);
        rs->tfar.resize(n);
    }
    auto outside = [&](const float* o) {
        return (o[0] - c) * (o[0] - c) + (o[1] - c) * (o[1] - c) + (o[2] - c) * (o[2] - c) >= r * r * 1.01f;
    };
    float centre[3];
    for (int i = 0; i < n; i++) {
        float o[3];
        if (near && i % 8 == 0) {
            do {
                for (float& x : centre) x = 0.006f + 0.988f * rnd();
            } while (!outside(centre));
        }
        do {
            for (int k = 0; k < 3; k++) o[k] = near ? centre[k] + 0.01f * (rnd() - 0.5f) : 0.001f + 0.998f * rnd();
        } while (!outside(o));
        float z = 2 * rnd() - 1, ph = 2 * pi * rnd(), s = std::sqrt(1 - z * z);
        float d[3] = {s * std::cos(ph), s * std::sin(ph), z};
        float t[3] = {0.375f + 0.25f * rnd(), 0.999f, 0.375f + 0.25f * rnd()};
        for (int k = 0; k < 3; k++) {
            closest.o[3 * i + k] = shadow.o[3 * i + k] = o[k];
            closest.d[3 * i + k] = d[k];
            shadow.d[3 * i + k] = t[k] - o[k];
        }
        closest.tfar[i] = INFINITY;
        shadow.tfar[i] = 0.9999f;
    }

    auto single = [&](const Rays& rs, bool occ) {
        long count = 0;
        RTCIntersectContext ctx;
        for (int i = 0; i < n; i++) {
            RTCRayHit rh;
            RTCRay& ray = rh.ray;
            ray.org_x = rs.o[3 * i], ray.org_y = rs.o[3 * i + 1], ray.org_z = rs.o[3 * i + 2];
            ray.dir_x = rs.d[3 * i], ray.dir_y = rs.d[3 * i + 1], ray.dir_z = rs.d[3 * i + 2];
            ray.tnear = 1e-30f, ray.tfar = rs.tfar[i], ray.mask = ~0u, ray.flags = 0, ray.time = 0;
            rtcInitIntersectContext(&ctx);
            if (occ) {
                rtcOccluded1(scene, &ctx, &ray);
                count += ray.tfar < 0;
            } else {
                rh.hit.geomID = rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                rtcIntersect1(scene, &ctx, &rh);
                count += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID && rh.hit.primID >= 12;
            }
        }
        return count;
    };
    auto packet = [&](const Rays& rs, bool occ) {
        long count = 0;
        RTCIntersectContext ctx;
        alignas(32) int valid[8];
        for (int i = 0; i < n; i += 8) {
            alignas(32) RTCRayHit8 rh;
            RTCRay8& ray = rh.ray;
            for (int j = 0; j < 8; j++) {
                int q = i + j;
                valid[j] = -1;
                ray.org_x[j] = rs.o[3 * q], ray.org_y[j] = rs.o[3 * q + 1], ray.org_z[j] = rs.o[3 * q + 2];
                ray.dir_x[j] = rs.d[3 * q], ray.dir_y[j] = rs.d[3 * q + 1], ray.dir_z[j] = rs.d[3 * q + 2];
                ray.tnear[j] = 1e-30f, ray.tfar[j] = rs.tfar[q], ray.mask[j] = ~0u, ray.flags[j] = 0;
                ray.time[j] = 0;
                rh.hit.geomID[j] = rh.hit.instID[0][j] = RTC_INVALID_GEOMETRY_ID;
            }
            rtcInitIntersectContext(&ctx);
            if (occ) {
                rtcOccluded8(valid, scene, &ctx, &ray);
                for (int j = 0; j < 8; j++) count += ray.tfar[j] < 0;
            } else {
                rtcIntersect8(valid, scene, &ctx, &rh);
                for (int j = 0; j < 8; j++)
                    count += rh.hit.geomID[j] != RTC_INVALID_GEOMETRY_ID && rh.hit.primID[j] >= 12;
            }
        }
        return count;
    };
    auto stream = [&](const Rays& rs, bool occ) {
        const int m = 256;
        std::vector<RTCRayHit> buf(m);
        long count = 0;
        RTCIntersectContext ctx;
        for (int i = 0; i < n; i += m) {
            for (int j = 0; j < m; j++) {
                int q = i + j;
                RTCRay& ray = buf[j].ray;
                ray.org_x = rs.o[3 * q], ray.org_y = rs.o[3 * q + 1], ray.org_z = rs.o[3 * q + 2];
                ray.dir_x = rs.d[3 * q], ray.dir_y = rs.d[3 * q + 1], ray.dir_z = rs.d[3 * q + 2];
                ray.tnear = 1e-30f, ray.tfar = rs.tfar[q], ray.mask = ~0u, ray.flags = 0, ray.time = 0;
                buf[j].hit.geomID = buf[j].hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            }
            rtcInitIntersectContext(&ctx);
            ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
            if (occ) {
                rtcOccluded1M(scene, &ctx, &buf[0].ray, m, sizeof(RTCRayHit));
                for (int j = 0; j < m; j++) count += buf[j].ray.tfar < 0;
            } else {
                rtcIntersect1M(scene, &ctx, buf.data(), m, sizeof(RTCRayHit));
                for (int j = 0; j < m; j++)
                    count += buf[j].hit.geomID != RTC_INVALID_GEOMETRY_ID && buf[j].hit.primID >= 12;
            }
        }
        return count;
    };

    printf("%zu triangles, %s origins\n", ntri, near ? "nearby" : "random");
    for (bool occ : {false, true}) {
        const Rays& rs = occ ? shadow : closest;
        double best[3] = {1e30, 1e30, 1e30};
        long counts[3];
        for (int rep = 0; rep < 3; rep++) {
            double t0 = now();
            counts[0] = single(rs, occ);
            double t1 = now();
            counts[1] = packet(rs, occ);
            double t2 = now();
            counts[2] = stream(rs, occ);
            double t3 = now();
            double t[3] = {t1 - t0, t2 - t1, t3 - t2};
            for (int k = 0; k < 3; k++) best[k] = std::fmin(best[k], t[k]);
        }
        printf("  %-9s ns/ray: single %6.1f  packet8 %6.1f (%.2fx)  stream %6.1f (%.2fx)  [hits %ld %ld %ld]\n",
               occ ? "occluded" : "intersect", best[0] / n * 1e9, best[1] / n * 1e9, best[0] / best[1],
               best[2] / n * 1e9, best[0] / best[2], counts[0], counts[1], counts[2]);
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(dev);
    return 0;
}
