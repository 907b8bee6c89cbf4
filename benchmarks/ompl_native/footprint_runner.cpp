// OMPL's planners at native speed on derrt's SE(2) footprint instances (benchmarks/ompl_footprint.py
// writes the input and reads the output; nothing in derrt depends on this).
//
//   ompl_footprint INPUT OUTPUT          plan the runs INPUT lists
//   ompl_footprint check INPUT OUTPUT    answer the validity queries INPUT lists (no planning)
//
// INPUT (whitespace-separated tokens, written by ompl_footprint.write_input / write_check_input):
//   derrt-ompl-footprint 1
//   instances N
//   then per instance:  bounds X0 X1 Y0 Y1 start X Y H goal X Y H R heading T goal_samples K range S
//                       footprint M x1 y1 ... xM yM radius R margin G   (the GROWN polygon, counter-clockwise)
//                       grid NY NX CELL OX OY  followed by NY tokens of NX '0'/'1' (row 0 = lowest y)
//                    or polygons P, then per polygon: rings K, per ring: M x1 y1 ... xM yM
//   plan mode:   runs M, then per run:  INSTANCE PLANNER (time|samples) AMOUNT SEED
//   check mode:  check REPEAT Q, then Q queries on instance 0, each one of
//                pose X Y H | motion AX AY AH BX BY BH | interp AX AY AH BX BY BH T
// OUTPUT, plan mode: one line per run:
//   RUN SOLVED COST TIME_S ITERATIONS FIRST_TIME_S N x1 y1 yaw1 ... xN yN yawN STATE_CHECKS MOTION_CHECKS POSES
// (ITERATIONS -1 for planners without a one-sample iteration; FIRST_TIME_S -1 if unsolved; STATE_CHECKS and
// MOTION_CHECKS count every call to the validity checker and the motion validator, POSES the footprint
// placements they made.) Check mode: one line per query ('0'/'1', or "x y yaw" for interp: OMPL's
// SE2StateSpace::interpolate), then "time_s T state_checks S motion_checks M poses P" for REPEAT passes over
// the queries (the time covers the queries only, not reading or writing).
//
// The geometry is derrt's FootprintChecker (derrt/footprint_checker.py), operation for operation where it
// decides: a pose (x, y, yaw) is valid when its position is inside the world's bounds and the grown footprint
// placed there (vertex (vx, vy) -> (x + cos(yaw) vx - sin(yaw) vy, y + sin(yaw) vx + cos(yaw) vy)) meets no
// obstacle -- touching counts. A motion a -> b (position along the segment, heading along the shorter arc) is
// valid when its end points are in bounds and the n + 1 poses a + (i / n) d are, d = b - a with its heading
// wrapped to [-pi, pi), n = max(1, ceil((|d_xy| + radius |d_yaw|) / (2 margin))) (derrt.footprint.sweep_poses),
// checked every COARSE-th pose first, then the rest, as derrt does. Grid cells are closed boxes; the placed
// polygon is tested against the occupied cells of its bounding box by a quadtree over a summed-area table
// (empty blocks are skipped, a block the polygon misses is skipped whole, a full block it meets is a hit), each
// block by an exact polygon-box test: an edge meets the box (separating axes), or the box lies inside the
// polygon. Polygon obstacles (with holes): edge crossings, or either polygon inside the other (even-odd).

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateValidityChecker.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/samplers/informed/RejectionInfSampler.h>
#include <ompl/base/spaces/SE2StateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/kpiece/KPIECE1.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

constexpr double PI = 3.141592653589793;   // Python's math.pi
constexpr double TWO_PI = 2.0 * PI;
constexpr int COARSE = 8;                  // derrt.footprint_checker.COARSE
constexpr int MAX_VERTICES = 256;

// Python's (and NumPy's) floored float modulo, so that wrap() is derrt's (a + pi) % 2pi - pi bit for bit.
double pyMod(double x, double y) {
    double m = std::fmod(x, y);
    if (m != 0.0) {
        if ((y < 0) != (m < 0)) m += y;
    } else {
        m = std::copysign(0.0, y);
    }
    return m;
}

double wrap(double a) { return pyMod(a + PI, TWO_PI) - PI; }

struct Vec { double x, y; };

double cross(Vec o, Vec a, Vec b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

bool segmentsCross(Vec a, Vec b, Vec c, Vec d) {   // closed segments intersect
    auto sign = [](double v) { return (v > 0) - (v < 0); };
    auto on = [](Vec p, Vec q, Vec r) {
        return std::min(p.x, q.x) <= r.x && r.x <= std::max(p.x, q.x) && std::min(p.y, q.y) <= r.y &&
               r.y <= std::max(p.y, q.y);
    };
    int o1 = sign(cross(a, b, c)), o2 = sign(cross(a, b, d)), o3 = sign(cross(c, d, a)), o4 = sign(cross(c, d, b));
    if (o1 != o2 && o3 != o4) return true;
    return (o1 == 0 && on(a, b, c)) || (o2 == 0 && on(a, b, d)) || (o3 == 0 && on(c, d, a)) ||
           (o4 == 0 && on(c, d, b));
}

bool insideRing(Vec q, const Vec *v, int m) {   // even-odd crossing test (q on no edge: callers make sure)
    bool in = false;
    for (int i = 0, j = m - 1; i < m; j = i++)
        if ((v[i].y > q.y) != (v[j].y > q.y) && q.x < (v[j].x - v[i].x) * (q.y - v[i].y) / (v[j].y - v[i].y) + v[i].x)
            in = !in;
    return in;
}

// The footprint placed at a pose: its vertices and bounding box.
struct Placed {
    Vec v[MAX_VERTICES];
    int m = 0;
    double x0, x1, y0, y1;
};

// Closed segment ab meets the closed box [x0, x1] x [y0, y1]: no separating axis among x, y and the segment's
// normal (both are convex).
bool segmentMeetsBox(Vec a, Vec b, double x0, double x1, double y0, double y1) {
    if (std::max(a.x, b.x) < x0 || std::min(a.x, b.x) > x1 || std::max(a.y, b.y) < y0 || std::min(a.y, b.y) > y1)
        return false;
    const Vec c[4] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
    int pos = 0, neg = 0;
    for (const Vec &q : c) {
        double s = cross(a, b, q);
        pos += s > 0;
        neg += s < 0;
    }
    return pos < 4 && neg < 4;
}

// The placed polygon (closed, any simple polygon) meets the closed box.
bool polygonMeetsBox(const Placed &p, double x0, double x1, double y0, double y1) {
    if (p.x1 < x0 || p.x0 > x1 || p.y1 < y0 || p.y0 > y1) return false;
    for (int i = 0; i < p.m; ++i)
        if (x0 <= p.v[i].x && p.v[i].x <= x1 && y0 <= p.v[i].y && p.v[i].y <= y1) return true;
    for (int i = 0, j = p.m - 1; i < p.m; j = i++)
        if (segmentMeetsBox(p.v[j], p.v[i], x0, x1, y0, y1)) return true;
    return insideRing({x0, y0}, p.v, p.m);   // no edge meets the box: it is wholly inside or wholly outside
}

struct Obstacle {
    std::vector<std::vector<Vec>> rings;   // exterior, then holes
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
};

struct Geometry {
    double bounds[4];                 // x0 x1 y0 y1: the reference point's box
    std::vector<Vec> grown;           // the grown footprint, robot frame
    double radius = 0, margin = 0, spacing = 0;
    bool hasObstacles = false;
    // grid
    bool isGrid = false;
    int ny = 0, nx = 0;
    double cell = 1, ox = 0, oy = 0;
    std::vector<unsigned char> blocked;   // row-major, row 0 = lowest y
    std::vector<int> sat;                 // (ny + 1) x (nx + 1) summed-area table
    // polygons
    std::vector<Obstacle> polygons;

    void buildTable() {
        sat.assign((size_t)(ny + 1) * (nx + 1), 0);
        for (int r = 0; r < ny; ++r)
            for (int c = 0; c < nx; ++c)
                sat[(size_t)(r + 1) * (nx + 1) + c + 1] = blocked[(size_t)r * nx + c] + sat[(size_t)r * (nx + 1) + c + 1] +
                                                          sat[(size_t)(r + 1) * (nx + 1) + c] - sat[(size_t)r * (nx + 1) + c];
    }

    int blockedIn(int r0, int r1, int c0, int c1) const {   // inclusive, already clipped
        auto at = [&](int r, int c) { return sat[(size_t)r * (nx + 1) + c]; };
        return at(r1 + 1, c1 + 1) - at(r0, c1 + 1) - at(r1 + 1, c0) + at(r0, c0);
    }

    bool inBounds(double x, double y) const {
        return bounds[0] <= x && x <= bounds[1] && bounds[2] <= y && y <= bounds[3];
    }

    void place(double x, double y, double yaw, Placed &p) const {   // derrt's Footprint.placed, same operations
        const double c = std::cos(yaw), s = std::sin(yaw);
        p.m = (int)grown.size();
        p.x0 = p.y0 = INFINITY;
        p.x1 = p.y1 = -INFINITY;
        for (int i = 0; i < p.m; ++i) {
            const Vec &v = grown[i];
            double px = x + c * v.x - s * v.y, py = y + s * v.x + c * v.y;
            p.v[i] = {px, py};
            p.x0 = std::min(p.x0, px); p.x1 = std::max(p.x1, px);
            p.y0 = std::min(p.y0, py); p.y1 = std::max(p.y1, py);
        }
    }

    // Whether the placed polygon meets an occupied cell in rows r0..r1, columns c0..c1 (clipped, inclusive).
    bool gridHit(const Placed &p, int r0, int r1, int c0, int c1) const {
        int n = blockedIn(r0, r1, c0, c1);
        if (n == 0) return false;
        if (!polygonMeetsBox(p, ox + c0 * cell, ox + (c1 + 1) * cell, oy + r0 * cell, oy + (r1 + 1) * cell))
            return false;
        if (n == (r1 - r0 + 1) * (c1 - c0 + 1)) return true;   // a full block is its box (closed cells)
        if (r1 - r0 >= c1 - c0) {
            int rm = (r0 + r1) / 2;
            return gridHit(p, r0, rm, c0, c1) || gridHit(p, rm + 1, r1, c0, c1);
        }
        int cm = (c0 + c1) / 2;
        return gridHit(p, r0, r1, c0, cm) || gridHit(p, r0, r1, cm + 1, c1);
    }

    bool polygonHit(const Placed &p) const {
        for (const Obstacle &o : polygons) {
            if (p.x1 < o.x0 || p.x0 > o.x1 || p.y1 < o.y0 || p.y0 > o.y1) continue;
            bool inside = false;   // p's first vertex inside the obstacle (even-odd over its rings)
            for (const auto &ring : o.rings) {
                const int m = (int)ring.size();
                for (int i = 0, j = m - 1; i < m; j = i++) {
                    Vec a = ring[j], b = ring[i];
                    if (std::max(a.x, b.x) < p.x0 || std::min(a.x, b.x) > p.x1 || std::max(a.y, b.y) < p.y0 ||
                        std::min(a.y, b.y) > p.y1)
                        continue;
                    for (int k = 0, l = p.m - 1; k < p.m; l = k++)
                        if (segmentsCross(p.v[l], p.v[k], a, b)) return true;
                }
                if (insideRing(p.v[0], ring.data(), m)) inside = !inside;
            }
            if (inside) return true;                                            // p inside the obstacle
            if (insideRing(o.rings[0][0], p.v, p.m)) return true;               // the obstacle inside p
        }
        return false;
    }

    bool clear(const Placed &p) const {   // the placed polygon meets no obstacle (no bounds test)
        if (!hasObstacles) return true;
        if (isGrid) {
            const double m = 1e-9 * cell;   // cells whose edge the box only touches are kept
            int c0 = std::max((int)std::floor((p.x0 - m - ox) / cell), 0);
            int c1 = std::min((int)std::floor((p.x1 + m - ox) / cell), nx - 1);
            int r0 = std::max((int)std::floor((p.y0 - m - oy) / cell), 0);
            int r1 = std::min((int)std::floor((p.y1 + m - oy) / cell), ny - 1);
            if (r0 > r1 || c0 > c1) return true;
            return !gridHit(p, r0, r1, c0, c1);
        }
        return !polygonHit(p);
    }

    bool poseClear(double x, double y, double yaw, long &poses) const {
        ++poses;
        Placed p;
        place(x, y, yaw, p);
        return clear(p);
    }

    // derrt's FootprintChecker._motion_clear (both end points already in bounds): the n + 1 poses, COARSE first.
    bool motionClear(const double *a, const double *b, long &poses) const {
        if (!hasObstacles) return true;
        double dx = b[0] - a[0], dy = b[1] - a[1], dh = wrap(b[2] - a[2]);
        int n = std::max((int)std::ceil((std::sqrt(dx * dx + dy * dy) + radius * std::fabs(dh)) / spacing), 1);
        const int coarse = std::min(COARSE, n);
        for (int pass = 0; pass < 2; ++pass)
            for (int i = 0; i <= n; ++i) {
                bool first = i % coarse == 0 || i == n;
                if (first != (pass == 0)) continue;
                double t = (double)i / (double)n;
                if (!poseClear(a[0] + t * dx, a[1] + t * dy, a[2] + t * dh, poses)) return false;
            }
        return true;
    }
};

struct Instance {
    double start[3], goal[3], goalRadius, headingTolerance, range;
    unsigned goalSamples;
    std::shared_ptr<Geometry> geometry;
};

void readPose(const ob::State *s, double *v) {
    const auto *st = s->as<ob::SE2StateSpace::StateType>();
    v[0] = st->getX(); v[1] = st->getY(); v[2] = st->getYaw();
}

void writePose(ob::State *s, double x, double y, double yaw) {
    auto *st = s->as<ob::SE2StateSpace::StateType>();
    st->setX(x); st->setY(y); st->setYaw(yaw);
}

class Validity : public ob::StateValidityChecker {
public:
    Validity(const ob::SpaceInformationPtr &si, std::shared_ptr<Geometry> g) : ob::StateValidityChecker(si), g_(g) {}
    bool isValid(const ob::State *s) const override {
        ++checks;
        double v[3];
        readPose(s, v);
        return g_->inBounds(v[0], v[1]) && g_->poseClear(v[0], v[1], v[2], poses);
    }
    mutable long checks = 0, poses = 0;

private:
    std::shared_ptr<Geometry> g_;
};

class Motion : public ob::MotionValidator {
public:
    Motion(const ob::SpaceInformationPtr &si, std::shared_ptr<Geometry> g) : ob::MotionValidator(si), g_(g) {}
    bool checkMotion(const ob::State *s1, const ob::State *s2) const override {
        double a[3], b[3];
        readPose(s1, a);
        readPose(s2, b);
        bool ok = g_->inBounds(a[0], a[1]) && g_->inBounds(b[0], b[1]) && g_->motionClear(a, b, poses);
        ok ? ++valid_ : ++invalid_;
        return ok;
    }
    // The poses in order; on a collision, the last valid pose before it, if the motion to it passes this same
    // check (it is then a motion derrt accepts too), else the start (fraction 0). KPIECE1 keeps such part-motions.
    bool checkMotion(const ob::State *s1, const ob::State *s2, std::pair<ob::State *, double> &last) const override {
        double a[3], b[3];
        readPose(s1, a);
        readPose(s2, b);   // before last.first is written: it may be s2 itself
        const Geometry &g = *g_;
        if (!g.inBounds(a[0], a[1])) {
            ++invalid_;
            si_->copyState(last.first, s1);
            last.second = 0.0;
            return false;
        }
        double dx = b[0] - a[0], dy = b[1] - a[1], dh = wrap(b[2] - a[2]);
        int n = std::max((int)std::ceil((std::sqrt(dx * dx + dy * dy) + g.radius * std::fabs(dh)) / g.spacing), 1);
        int bad = -1;
        for (int i = 0; i <= n && bad < 0; ++i) {
            double t = (double)i / (double)n, x = a[0] + t * dx, y = a[1] + t * dy;
            if (!g.inBounds(x, y) || !g.poseClear(x, y, a[2] + t * dh, poses)) bad = i;
        }
        if (bad < 0) {
            ++valid_;
            return true;
        }
        ++invalid_;
        last.second = 0.0;
        if (bad >= 2) {
            double t = (double)(bad - 1) / (double)n, c[3] = {a[0] + t * dx, a[1] + t * dy, wrap(a[2] + t * dh)};
            if (g.inBounds(c[0], c[1]) && g.motionClear(a, c, poses)) {
                writePose(last.first, c[0], c[1], c[2]);
                last.second = t;
                return false;
            }
        }
        si_->copyState(last.first, s1);
        return false;
    }
    mutable long poses = 0;

private:
    std::shared_ptr<Geometry> g_;
};

// derrt's SE(2) goal region: the position within R of the goal's and the heading within T of its heading.
// distanceGoal is sqrt of derrt's Problem.goal_gap_sq, max(|dp|, |dyaw| R / T); isSatisfied is derrt's own test.
class PoseGoal : public ob::GoalSampleableRegion {
public:
    PoseGoal(const ob::SpaceInformationPtr &si, const Instance &s)
      : ob::GoalSampleableRegion(si), samples_(s.goalSamples) {
        std::copy(s.goal, s.goal + 3, g_);
        r_ = s.goalRadius;
        tol_ = s.headingTolerance;
        scale_ = (r_ > 0 ? r_ : 1.0) / tol_;
        setThreshold(r_);
    }
    double gapSq(const ob::State *st) const {
        double v[3];
        readPose(st, v);
        double dx = v[0] - g_[0], dy = v[1] - g_[1], turn = wrap(v[2] - g_[2]) * scale_;
        return std::max(dx * dx + dy * dy, turn * turn);
    }
    double distanceGoal(const ob::State *st) const override { return std::sqrt(gapSq(st)); }
    bool isSatisfied(const ob::State *st) const override { return isSatisfied(st, nullptr); }
    bool isSatisfied(const ob::State *st, double *distance) const override {
        double gap = gapSq(st);
        if (distance != nullptr) *distance = std::sqrt(gap);
        return gap <= r_ * r_;
    }
    // Uniform in the disc times the heading interval; up to 100 draws for one in the goal and valid.
    void sampleGoal(ob::State *st) const override {
        for (int attempt = 0; attempt < 100; ++attempt) {
            double rho = r_ * std::sqrt(rng_.uniform01()), phi = rng_.uniformReal(-PI, PI);
            double yaw = tol_ >= PI ? rng_.uniformReal(-PI, PI) : wrap(g_[2] + rng_.uniformReal(-tol_, tol_));
            writePose(st, g_[0] + rho * std::cos(phi), g_[1] + rho * std::sin(phi), yaw);
            if (isSatisfied(st) && si_->isValid(st)) return;
        }
    }
    unsigned int maxSampleCount() const override { return samples_; }
    // The cost of the shortest motion to the region (SE(2)'s metric: position + 0.5 shorter arc): admissible.
    double costToGo(const ob::State *st) const {
        double v[3];
        readPose(st, v);
        double dp = std::hypot(v[0] - g_[0], v[1] - g_[1]), turn = std::fabs(wrap(v[2] - g_[2]));
        return std::max(dp - r_, 0.0) + 0.5 * std::max(turn - tol_, 0.0);
    }

private:
    double g_[3], r_, tol_, scale_;
    unsigned samples_;
    mutable ompl::RNG rng_;
};

// Path length, with an admissible cost-to-go to the pose region and rejection sampling of the informed set
// (OMPL's direct path-length sampler takes a goal region for a finite set of goal states).
class PathLength : public ob::PathLengthOptimizationObjective {
public:
    explicit PathLength(const ob::SpaceInformationPtr &si) : ob::PathLengthOptimizationObjective(si) {
        setCostToGoHeuristic([](const ob::State *st, const ob::Goal *goal) {
            return ob::Cost(goal->as<PoseGoal>()->costToGo(st));
        });
    }
    ob::InformedSamplerPtr allocInformedStateSampler(const ob::ProblemDefinitionPtr &pdef,
                                                     unsigned int maxCalls) const override {
        return std::make_shared<ob::RejectionInfSampler>(pdef, maxCalls);
    }
};

template <class T> T next(std::istream &in, const char *what) {
    T v;
    if (!(in >> v)) throw std::runtime_error(std::string("bad input: expected ") + what);
    return v;
}

void expect(std::istream &in, const std::string &word) {
    std::string w = next<std::string>(in, word.c_str());
    if (w != word) throw std::runtime_error("bad input: expected '" + word + "', got '" + w + "'");
}

Instance readInstance(std::istream &in) {
    Instance s;
    auto g = std::make_shared<Geometry>();
    expect(in, "bounds");
    for (double &b : g->bounds) b = next<double>(in, "bounds");
    expect(in, "start");
    for (double &v : s.start) v = next<double>(in, "start");
    expect(in, "goal");
    for (double &v : s.goal) v = next<double>(in, "goal");
    s.goalRadius = next<double>(in, "goal radius");
    expect(in, "heading");
    s.headingTolerance = next<double>(in, "heading tolerance");
    if (!(s.headingTolerance > 0)) throw std::runtime_error("bad input: heading tolerance must be > 0");
    expect(in, "goal_samples");
    s.goalSamples = next<unsigned>(in, "goal samples");
    expect(in, "range");
    s.range = next<double>(in, "range");
    expect(in, "footprint");
    int m = next<int>(in, "footprint vertex count");
    if (m < 3 || m > MAX_VERTICES) throw std::runtime_error("bad input: a footprint of 3 to 256 vertices");
    g->grown.resize(m);
    for (auto &v : g->grown) { v.x = next<double>(in, "x"); v.y = next<double>(in, "y"); }
    expect(in, "radius");
    g->radius = next<double>(in, "footprint radius");
    expect(in, "margin");
    g->margin = next<double>(in, "footprint margin");
    if (!(g->margin > 0)) throw std::runtime_error("bad input: the footprint's margin must be > 0");
    g->spacing = 2.0 * g->margin;
    std::string kind = next<std::string>(in, "grid or polygons");
    if (kind == "grid") {
        g->isGrid = true;
        g->ny = next<int>(in, "rows"); g->nx = next<int>(in, "columns");
        g->cell = next<double>(in, "cell"); g->ox = next<double>(in, "origin"); g->oy = next<double>(in, "origin");
        g->blocked.resize((size_t)g->ny * g->nx);
        for (int r = 0; r < g->ny; ++r) {
            std::string row = next<std::string>(in, "grid row");
            if ((int)row.size() != g->nx) throw std::runtime_error("bad input: a grid row of the wrong length");
            for (int c = 0; c < g->nx; ++c) g->blocked[(size_t)r * g->nx + c] = row[c] == '1';
        }
        g->buildTable();
        g->hasObstacles = std::any_of(g->blocked.begin(), g->blocked.end(), [](unsigned char b) { return b; });
    } else if (kind == "polygons") {
        int n = next<int>(in, "polygon count");
        g->polygons.resize(n);
        for (auto &o : g->polygons) {
            expect(in, "rings");
            o.rings.resize(next<int>(in, "ring count"));
            for (auto &ring : o.rings) {
                ring.resize(next<int>(in, "ring size"));
                for (auto &v : ring) { v.x = next<double>(in, "x"); v.y = next<double>(in, "y"); }
                if (ring.size() < 3) throw std::runtime_error("bad input: a ring of fewer than 3 vertices");
            }
            if (o.rings.empty()) throw std::runtime_error("bad input: a polygon without rings");
            for (const Vec &v : o.rings[0]) {
                o.x0 = std::min(o.x0, v.x); o.x1 = std::max(o.x1, v.x);
                o.y0 = std::min(o.y0, v.y); o.y1 = std::max(o.y1, v.y);
            }
        }
        g->hasObstacles = n > 0;
    } else {
        throw std::runtime_error("bad input: unknown geometry '" + kind + "'");
    }
    s.geometry = g;
    return s;
}

struct Setup {
    std::shared_ptr<ob::SE2StateSpace> space;
    ob::SpaceInformationPtr si;
    std::shared_ptr<Validity> validity;
    std::shared_ptr<Motion> motion;
};

Setup makeSpace(const Instance &s) {
    Setup u;
    const double *b = s.geometry->bounds;
    u.space = std::make_shared<ob::SE2StateSpace>();   // weights: position 1, SO(2) 0.5 (derrt's SE2)
    ob::RealVectorBounds rb(2);
    rb.setLow(0, b[0]); rb.setHigh(0, b[1]); rb.setLow(1, b[2]); rb.setHigh(1, b[3]);
    u.space->setBounds(rb);
    u.si = std::make_shared<ob::SpaceInformation>(u.space);
    u.validity = std::make_shared<Validity>(u.si, s.geometry);
    u.motion = std::make_shared<Motion>(u.si, s.geometry);
    u.si->setStateValidityChecker(u.validity);
    u.si->setMotionValidator(u.motion);
    u.si->setup();
    return u;
}

using Clock = std::chrono::steady_clock;

void run(const Instance &s, const std::string &name, const std::string &budget, double amount, unsigned seed,
         int id, std::ostream &out) {
    static bool seeded = false;   // OMPL takes one seed per process, before its first generator
    if (!seeded) { ompl::RNG::setSeed(seed); seeded = true; }
    auto t0 = Clock::now();   // setup is inside the budget, as for derrt
    Setup u = makeSpace(s);
    const ob::SpaceInformationPtr &si = u.si;
    ob::ScopedState<ob::SE2StateSpace> start(u.space);
    start->setX(s.start[0]); start->setY(s.start[1]); start->setYaw(s.start[2]);
    auto pdef = std::make_shared<ob::ProblemDefinition>(si);
    pdef->addStartState(start.get());
    pdef->setGoal(std::make_shared<PoseGoal>(si, s));
    auto objective = std::make_shared<PathLength>(si);
    pdef->setOptimizationObjective(objective);
    ob::PlannerPtr planner;
    og::RRTstar *rrtstar = nullptr;
    if (name == "RRTstar") {
        auto p = std::make_shared<og::RRTstar>(si);
        p->setRange(s.range);
        p->setGoalBias(0.05);
        rrtstar = p.get();
        planner = p;
    } else if (name == "RRTConnect") {
        auto p = std::make_shared<og::RRTConnect>(si);
        p->setRange(s.range);
        planner = p;
    } else if (name == "KPIECE1") {
        auto p = std::make_shared<og::KPIECE1>(si);
        p->setRange(s.range);
        planner = p;
    } else if (name == "BITstar") {
        planner = std::make_shared<og::BITstar>(si);
    } else {
        throw std::runtime_error("unknown planner '" + name + "'");
    }
    planner->setProblemDefinition(pdef);
    planner->setup();
    if (budget == "samples" && rrtstar == nullptr) throw std::runtime_error(name + " has no sample budget");
    double first = -1;   // anytime planners report each better path through this callback
    pdef->setIntermediateSolutionCallback([&](const ob::Planner *, const std::vector<const ob::State *> &,
                                              const ob::Cost) {
        if (first < 0) first = std::chrono::duration<double>(Clock::now() - t0).count();
    });
    auto deadline = t0 + std::chrono::duration<double>(amount);
    ob::PlannerTerminationCondition ptc([&] {
        auto now = Clock::now();
        if (first < 0 && pdef->hasExactSolution()) first = std::chrono::duration<double>(now - t0).count();
        if (budget == "samples") return rrtstar->numIterations() >= (unsigned)amount;
        return now >= deadline;
    });
    planner->solve(ptc);
    double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    bool solved = pdef->hasExactSolution();
    if (solved && first < 0) first = elapsed;
    out << id << ' ' << solved << ' ' << std::setprecision(17);
    std::vector<double> poses;
    if (solved) {
        auto path = pdef->getSolutionPath()->as<og::PathGeometric>();
        out << path->length();
        for (size_t i = 0; i < path->getStateCount(); ++i) {
            double v[3];
            readPose(path->getState(i), v);
            poses.insert(poses.end(), v, v + 3);
        }
    } else {
        out << -1;
    }
    long iterations = rrtstar ? (long)rrtstar->numIterations() : -1;
    out << ' ' << elapsed << ' ' << iterations << ' ' << first << ' ' << poses.size() / 3;
    for (double v : poses) out << ' ' << v;
    out << ' ' << u.validity->checks << ' ' << u.motion->getCheckedMotionCount() << ' '
        << u.validity->poses + u.motion->poses << '\n';
}

int plan(std::istream &in, std::ostream &out, const std::vector<Instance> &instances) {
    expect(in, "runs");
    int n = next<int>(in, "run count");
    for (int i = 0; i < n; ++i) {
        int k = next<int>(in, "instance index");
        std::string planner = next<std::string>(in, "planner"), budget = next<std::string>(in, "budget");
        double amount = next<double>(in, "amount");
        unsigned seed = next<unsigned>(in, "seed");
        if (k < 0 || k >= (int)instances.size()) throw std::runtime_error("bad input: instance index");
        run(instances[k], planner, budget, amount, seed, i, out);
        out.flush();
    }
    return 0;
}

struct Query {
    int kind;   // 0 pose, 1 motion, 2 interp
    double a[3], b[3], t;
};

int check(std::istream &in, std::ostream &out, const std::vector<Instance> &instances) {
    if (instances.empty()) throw std::runtime_error("bad input: check needs an instance");
    expect(in, "check");
    int repeat = next<int>(in, "repeat count"), n = next<int>(in, "query count");
    std::vector<Query> queries(n);
    for (auto &q : queries) {
        std::string kind = next<std::string>(in, "query kind");
        q.kind = kind == "pose" ? 0 : kind == "motion" ? 1 : kind == "interp" ? 2 : -1;
        if (q.kind < 0) throw std::runtime_error("bad input: unknown query '" + kind + "'");
        for (double &v : q.a) v = next<double>(in, "pose");
        if (q.kind > 0)
            for (double &v : q.b) v = next<double>(in, "pose");
        if (q.kind == 2) q.t = next<double>(in, "fraction");
    }
    Setup u = makeSpace(instances[0]);
    ob::State *s1 = u.si->allocState(), *s2 = u.si->allocState(), *s3 = u.si->allocState();
    std::vector<double> answers;
    answers.reserve((size_t)n);
    auto t0 = Clock::now();
    for (int r = 0; r < std::max(repeat, 1); ++r)
        for (const Query &q : queries) {
            writePose(s1, q.a[0], q.a[1], q.a[2]);
            double answer;
            if (q.kind == 0) {
                answer = u.validity->isValid(s1);
            } else {
                writePose(s2, q.b[0], q.b[1], q.b[2]);
                if (q.kind == 1) {
                    answer = u.motion->checkMotion(s1, s2);
                } else {
                    u.space->interpolate(s1, s2, q.t, s3);
                    answer = 0;
                    if (r == 0) {
                        double v[3];
                        readPose(s3, v);
                        answers.insert(answers.end(), v, v + 3);
                    }
                }
            }
            if (r == 0 && q.kind < 2) answers.push_back(answer);
        }
    double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    out << std::setprecision(17);
    size_t at = 0;
    for (const Query &q : queries) {
        if (q.kind < 2) {
            out << (answers[at++] != 0) << '\n';
        } else {
            out << answers[at] << ' ' << answers[at + 1] << ' ' << answers[at + 2] << '\n';
            at += 3;
        }
    }
    out << "time_s " << elapsed << " state_checks " << u.validity->checks << " motion_checks "
        << u.motion->getCheckedMotionCount() << " poses " << u.validity->poses + u.motion->poses << '\n';
    u.si->freeState(s1); u.si->freeState(s2); u.si->freeState(s3);
    return 0;
}

}  // namespace

int main(int argc, char **argv) {
    bool checking = argc == 4 && std::string(argv[1]) == "check";
    if (argc != 3 && !checking) {
        std::cerr << "usage: ompl_footprint [check] INPUT OUTPUT\n";
        return 2;
    }
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
    try {
        const char *input = argv[argc - 2], *output = argv[argc - 1];
        std::ifstream in(input);
        if (!in) throw std::runtime_error(std::string("cannot read ") + input);
        expect(in, "derrt-ompl-footprint");
        if (next<int>(in, "format version") != 1) throw std::runtime_error("unknown format version");
        expect(in, "instances");
        std::vector<Instance> instances(next<int>(in, "instance count"));
        for (auto &s : instances) s = readInstance(in);
        std::ofstream out(output);
        if (!out) throw std::runtime_error(std::string("cannot write ") + output);
        return checking ? check(in, out, instances) : plan(in, out, instances);
    } catch (const std::exception &e) {
        std::cerr << "ompl_footprint: " << e.what() << '\n';
        return 1;
    }
}
