// Feasibility prototype (not shipped): the simulated fingertip sensors' raw pad forces computed inside
// pybullet's physics server after every step, the same arithmetic as gws.sim_backend.tactile._raw.
#include "SharedMemoryPublic.h"
#include "PhysicsClientC_API.h"
#include "plugins/b3PluginContext.h"
#include "plugins/b3PluginAPI.h"
#include <time.h>

extern "C" {
struct GwsPads {
    int enabled, body, pads[3];
    long steps;
    double raw[9];
    long ns;
};
B3_SHARED_API GwsPads gws_pads_state = {0, -1, {-1, -1, -1}, 0, {0}, 0};
}

static void rotate_into(const double* q, const double* v, double* out) {
    double x = -q[0], y = -q[1], z = -q[2], w = q[3];
    double vx = v[0], vy = v[1], vz = v[2];
    double tx = 2.0 * (y * vz - z * vy);
    double ty = 2.0 * (z * vx - x * vz);
    double tz = 2.0 * (x * vy - y * vx);
    out[0] = vx + w * tx + (y * tz - z * ty);
    out[1] = vy + w * ty + (z * tx - x * tz);
    out[2] = vz + w * tz + (x * ty - y * tx);
}

static void compute(struct b3PluginContext* context, GwsPads& s);
extern "C" B3_SHARED_API int initPlugin_gws(struct b3PluginContext* context) { return SHARED_MEMORY_MAGIC_NUMBER; }
extern "C" B3_SHARED_API void exitPlugin_gws(struct b3PluginContext* context) {}
extern "C" B3_SHARED_API int executePluginCommand_gws(struct b3PluginContext* context, const struct b3PluginArguments* a) {
    if (a->m_numInts == 4) {
        gws_pads_state.body = a->m_ints[0];
        for (int i = 0; i < 3; i++) gws_pads_state.pads[i] = a->m_ints[1 + i];
        gws_pads_state.enabled = 1;
    } else {
        gws_pads_state.enabled = 0;
    }
    return 0;
}
extern "C" B3_SHARED_API int postTickPluginCallback_gws(struct b3PluginContext* context) {
    GwsPads& s = gws_pads_state;
    s.steps++;
    if (!s.enabled) return 0;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    compute(context, s);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    s.ns += (t1.tv_sec - t0.tv_sec) * 1000000000L + (t1.tv_nsec - t0.tv_nsec);
    return 0;
}
static void compute(struct b3PluginContext* context, GwsPads& s) {
    b3PhysicsClientHandle c = context->m_physClient;
    b3SharedMemoryCommandHandle cmd = b3InitRequestContactPointInformation(c);
    b3SetContactFilterBodyA(cmd, s.body);
    b3SubmitClientCommandAndWaitStatus(c, cmd);
    b3ContactInformation info;
    b3GetContactPointInformation(c, &info);
    double fw[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
    bool any = false, pushed[3] = {false, false, false};
    for (int k = 0; k < info.m_numContactPoints; k++) {
        const b3ContactPointData& p = info.m_contactPointData[k];
        int i = -1;
        for (int j = 0; j < 3; j++) if (p.m_linkIndexA == s.pads[j]) i = j;
        if (i < 0 || p.m_bodyUniqueIdB == s.body) continue;
        any = true;
        const double* n = p.m_contactNormalOnBInWS;
        const double* d1 = p.m_linearFrictionDirection1;
        const double* d2 = p.m_linearFrictionDirection2;
        double fn = p.m_normalForce, f1 = p.m_linearFrictionForce1, f2 = p.m_linearFrictionForce2;
        fw[i][0] += fn * n[0] + f1 * d1[0] + f2 * d2[0];
        fw[i][1] += fn * n[1] + f1 * d1[1] + f2 * d2[1];
        fw[i][2] += fn * n[2] + f1 * d1[2] + f2 * d2[2];
    }
    for (int j = 0; j < 9; j++) s.raw[j] = 0.0;
    if (!any) return;
    int npushed = 0;
    for (int i = 0; i < 3; i++) {
        pushed[i] = fw[i][0] != 0.0 || fw[i][1] != 0.0 || fw[i][2] != 0.0;
        npushed += pushed[i];
    }
    if (!npushed) return;
    b3SharedMemoryCommandHandle st = b3RequestActualStateCommandInit(c, s.body);
    b3SharedMemoryStatusHandle sh = b3SubmitClientCommandAndWaitStatus(c, st);
    for (int i = 0; i < 3; i++) {
        if (!pushed[i]) continue;
        b3LinkState ls;
        b3GetLinkState(c, sh, s.pads[i], &ls);
        double r[3];
        rotate_into(ls.m_worldLinkFrameOrientation, fw[i], r);
        s.raw[3 * i] = -r[0]; s.raw[3 * i + 1] = -r[1]; s.raw[3 * i + 2] = -r[2];
    }
}
