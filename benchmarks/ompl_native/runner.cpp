// OMPL's planners at native speed on derrt's instances (benchmarks/ompl_native.py writes the
// input and reads the output; nothing in derrt depends on this).
//
//   ompl_native INPUT OUTPUT
//
// INPUT (whitespace-separated tokens, written by ompl_native.write_input):
//   derrt-ompl-native 1
//   instances N
//   then per instance:  bounds X0 X1 Y0 Y1 start X Y goal X Y R robot R tol T range S
//                       grid NY NX CELL OX OY  followed by NY tokens of NX '0'/'1' (row 0 = lowest y)
//                    or polygons P, then per polygon: rings K, per ring: M x1 y1 ... xM yM
//   runs M
//   then per run:       INSTANCE PLANNER (time|samples) AMOUNT SEED
// OUTPUT: one line per run:
//   RUN SOLVED COST TIME_S ITERATIONS FIRST_TIME_S N x1 y1 ... xN yN
// (ITERATIONS -1 for planners without a one-sample iteration; FIRST_TIME_S -1 if unsolved.)
//
// The geometry is derrt's: a state is valid when the robot's disc (radius R) keeps clear of
// every obstacle, a motion when the swept disc does; contact within T (derrt's contact
// tolerance, 1e-9 of the map's diagonal) collides, touching included. Grid cells are
// closed boxes, tested against the segment with a summed-area table to skip empty regions;
// polygons (with holes) by even-odd inside tests and segment-to-edge distances. No
// discretisation: the motion check is exact, as derrt's.

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateValidityChecker.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/rrt/InformedRRTstar.h>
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

struct Vec { double x, y; };

double dot(Vec a, Vec b) { return a.x * b.x + a.y * b.y; }
Vec sub(Vec a, Vec b) { return {a.x - b.x, a.y - b.y}; }
double cross(Vec a, Vec b) { return a.x * b.y - a.y * b.x; }

double pointSegment(Vec p, Vec a, Vec b) {
    Vec ab = sub(b, a);
    double l2 = dot(ab, ab);
    double t = l2 > 0 ? std::clamp(dot(sub(p, a), ab) / l2, 0.0, 1.0) : 0.0;
    Vec q{a.x + t * ab.x - p.x, a.y + t * ab.y - p.y};
    return std::sqrt(dot(q, q));
}

bool segmentsCross(Vec a, Vec b, Vec c, Vec d) {   // closed segments intersect
    auto orient = [](Vec p, Vec q, Vec r) { double v = cross(sub(q, p), sub(r, p)); return (v > 0) - (v < 0); };
    auto on = [](Vec p, Vec q, Vec r) {
        return std::min(p.x, q.x) <= r.x && r.x <= std::max(p.x, q.x) && std::min(p.y, q.y) <= r.y &&
               r.y <= std::max(p.y, q.y);
    };
    int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    if (o1 != o2 && o3 != o4) return true;
    return (o1 == 0 && on(a, b, c)) || (o2 == 0 && on(a, b, d)) || (o3 == 0 && on(c, d, a)) ||
           (o4 == 0 && on(c, d, b));
}

double segmentSegment(Vec a, Vec b, Vec c, Vec d) {
    if (segmentsCross(a, b, c, d)) return 0.0;
    return std::min({pointSegment(a, c, d), pointSegment(b, c, d), pointSegment(c, a, b), pointSegment(d, a, b)});
}

// Distance from segment ab to the closed box [x0, x1] x [y0, y1] (0 if they meet).
double segmentBox(Vec a, Vec b, double x0, double x1, double y0, double y1) {
    // Liang-Barsky clip of the segment against the closed box
    double t0 = 0, t1 = 1, dx = b.x - a.x, dy = b.y - a.y;
    bool meets = true;
    const double p[4] = {-dx, dx, -dy, dy}, q[4] = {a.x - x0, x1 - a.x, a.y - y0, y1 - a.y};
    for (int i = 0; i < 4 && meets; ++i) {
        if (p[i] == 0) {
            if (q[i] < 0) meets = false;
        } else {
            double t = q[i] / p[i];
            if (p[i] < 0) t0 = std::max(t0, t); else t1 = std::min(t1, t);
            if (t0 > t1) meets = false;
        }
    }
    if (meets) return 0.0;
    Vec c[4] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
    double best = INFINITY;
    for (int i = 0; i < 4; ++i) best = std::min(best, segmentSegment(a, b, c[i], c[(i + 1) % 4]));
    return best;
}

struct Geometry {
    double radius = 0, tol = 0;   // contact within radius + tol collides
    // grid
    bool isGrid = false;
    int ny = 0, nx = 0;
    double cell = 1, ox = 0, oy = 0;
    std::vector<unsigned char> blocked;   // row-major, row 0 = lowest y
    std::vector<int> sat;                 // (ny + 1) x (nx + 1) summed-area table
    // polygons: each a list of rings (exterior and holes), even-odd
    std::vector<std::vector<std::vector<Vec>>> polygons;

    void buildTable() {
        sat.assign((ny + 1) * (nx + 1), 0);
        for (int r = 0; r < ny; ++r)
            for (int c = 0; c < nx; ++c)
                sat[(r + 1) * (nx + 1) + c + 1] = blocked[r * nx + c] + sat[r * (nx + 1) + c + 1] +
                                                  sat[(r + 1) * (nx + 1) + c] - sat[r * (nx + 1) + c];
    }

    int blockedIn(int r0, int r1, int c0, int c1) const {   // inclusive ranges, clipped
        r0 = std::max(r0, 0); c0 = std::max(c0, 0); r1 = std::min(r1, ny - 1); c1 = std::min(c1, nx - 1);
        if (r0 > r1 || c0 > c1) return 0;
        auto at = [&](int r, int c) { return sat[r * (nx + 1) + c]; };
        return at(r1 + 1, c1 + 1) - at(r0, c1 + 1) - at(r1 + 1, c0) + at(r0, c0);
    }

    bool clear(Vec a, Vec b) const {   // the disc swept from a to b touches no obstacle
        if (isGrid) {
            const double reach = radius + tol, m = reach + 1e-9 * cell;
            int c0 = (int)std::floor((std::min(a.x, b.x) - m - ox) / cell);
            int c1 = (int)std::floor((std::max(a.x, b.x) + m - ox) / cell);
            int r0 = (int)std::floor((std::min(a.y, b.y) - m - oy) / cell);
            int r1 = (int)std::floor((std::max(a.y, b.y) + m - oy) / cell);
            if (blockedIn(r0, r1, c0, c1) == 0) return true;
            r0 = std::max(r0, 0); c0 = std::max(c0, 0); r1 = std::min(r1, ny - 1); c1 = std::min(c1, nx - 1);
            for (int r = r0; r <= r1; ++r)
                for (int c = c0; c <= c1; ++c) {
                    if (!blocked[r * nx + c]) continue;
                    double x0 = ox + c * cell, y0 = oy + r * cell;
                    if (segmentBox(a, b, x0, x0 + cell, y0, y0 + cell) <= reach) return false;
                }
            return true;
        }
        for (const auto &rings : polygons) {
            bool inside = false;
            for (const auto &ring : rings) {
                for (size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
                    Vec p = ring[i], q = ring[j];
                    if (segmentSegment(a, b, p, q) <= radius + tol) return false;
                    if ((p.y > a.y) != (q.y > a.y) && a.x < (q.x - p.x) * (a.y - p.y) / (q.y - p.y) + p.x)
                        inside = !inside;
                }
            }
            if (inside) return false;   // the whole segment is inside (it crosses no edge)
        }
        return true;
    }
};

struct Instance {
    double bounds[4], start[2], goal[2], goalRadius, range;
    std::shared_ptr<Geometry> geometry;
};

class Validity : public ob::StateValidityChecker {
public:
    Validity(const ob::SpaceInformationPtr &si, std::shared_ptr<Geometry> g) : ob::StateValidityChecker(si), g_(g) {}
    bool isValid(const ob::State *s) const override {
        const double *v = s->as<ob::RealVectorStateSpace::StateType>()->values;
        return si_->satisfiesBounds(s) && g_->clear({v[0], v[1]}, {v[0], v[1]});
    }
private:
    std::shared_ptr<Geometry> g_;
};

class Motion : public ob::MotionValidator {
public:
    Motion(const ob::SpaceInformationPtr &si, std::shared_ptr<Geometry> g) : ob::MotionValidator(si), g_(g) {}
    bool checkMotion(const ob::State *s1, const ob::State *s2) const override {
        const double *a = s1->as<ob::RealVectorStateSpace::StateType>()->values;
        const double *b = s2->as<ob::RealVectorStateSpace::StateType>()->values;
        bool ok = si_->satisfiesBounds(s2) && g_->clear({a[0], a[1]}, {b[0], b[1]});
        ok ? ++valid_ : ++invalid_;
        return ok;
    }
    bool checkMotion(const ob::State *s1, const ob::State *s2, std::pair<ob::State *, double> &last) const override {
        if (checkMotion(s1, s2)) return true;
        si_->copyState(last.first, s1);   // conservative: no valid part is reported
        last.second = 0.0;
        return false;
    }
private:
    std::shared_ptr<Geometry> g_;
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
    expect(in, "bounds");
    for (double &b : s.bounds) b = next<double>(in, "bounds");
    expect(in, "start");
    s.start[0] = next<double>(in, "start"); s.start[1] = next<double>(in, "start");
    expect(in, "goal");
    s.goal[0] = next<double>(in, "goal"); s.goal[1] = next<double>(in, "goal");
    s.goalRadius = next<double>(in, "goal radius");
    auto g = std::make_shared<Geometry>();
    expect(in, "robot");
    g->radius = next<double>(in, "robot radius");
    expect(in, "tol");
    g->tol = next<double>(in, "contact tolerance");
    expect(in, "range");
    s.range = next<double>(in, "range");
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
    } else if (kind == "polygons") {
        int n = next<int>(in, "polygon count");
        g->polygons.resize(n);
        for (auto &rings : g->polygons) {
            expect(in, "rings");
            rings.resize(next<int>(in, "ring count"));
            for (auto &ring : rings) {
                ring.resize(next<int>(in, "ring size"));
                for (auto &v : ring) { v.x = next<double>(in, "x"); v.y = next<double>(in, "y"); }
            }
        }
    } else {
        throw std::runtime_error("bad input: unknown geometry '" + kind + "'");
    }
    s.geometry = g;
    return s;
}

using Clock = std::chrono::steady_clock;

void run(const Instance &s, const std::string &name, const std::string &budget, double amount, unsigned seed,
         int id, std::ostream &out) {
    static bool seeded = false;   // OMPL takes one seed per process, before its first generator
    if (!seeded) { ompl::RNG::setSeed(seed); seeded = true; }
    auto t0 = Clock::now();   // setup is inside the budget, as for derrt
    auto space = std::make_shared<ob::RealVectorStateSpace>(2);
    ob::RealVectorBounds b(2);
    b.setLow(0, s.bounds[0]); b.setHigh(0, s.bounds[1]); b.setLow(1, s.bounds[2]); b.setHigh(1, s.bounds[3]);
    space->setBounds(b);
    auto si = std::make_shared<ob::SpaceInformation>(space);
    si->setStateValidityChecker(std::make_shared<Validity>(si, s.geometry));
    si->setMotionValidator(std::make_shared<Motion>(si, s.geometry));
    si->setup();
    ob::ScopedState<> start(space), goal(space);
    start[0] = s.start[0]; start[1] = s.start[1]; goal[0] = s.goal[0]; goal[1] = s.goal[1];
    auto pdef = std::make_shared<ob::ProblemDefinition>(si);
    pdef->setStartAndGoalStates(start, goal, s.goalRadius);
    pdef->setOptimizationObjective(std::make_shared<ob::PathLengthOptimizationObjective>(si));
    ob::PlannerPtr planner;
    og::RRTstar *rrtstar = nullptr;
    if (name == "RRTstar" || name == "InformedRRTstar") {
        auto p = name == "RRTstar" ? std::make_shared<og::RRTstar>(si) : std::make_shared<og::InformedRRTstar>(si);
        p->setRange(s.range);
        p->setGoalBias(0.05);
        rrtstar = p.get();
        planner = p;
    } else if (name == "RRTConnect") {
        auto p = std::make_shared<og::RRTConnect>(si);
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
    std::vector<double> xy;
    if (solved) {
        auto path = pdef->getSolutionPath()->as<og::PathGeometric>();
        out << path->length();
        for (size_t i = 0; i < path->getStateCount(); ++i) {
            const double *v = path->getState(i)->as<ob::RealVectorStateSpace::StateType>()->values;
            xy.push_back(v[0]); xy.push_back(v[1]);
        }
    } else {
        out << -1;
    }
    long iterations = rrtstar ? (long)rrtstar->numIterations() : -1;
    out << ' ' << elapsed << ' ' << iterations << ' ' << first << ' ' << xy.size() / 2;
    for (double v : xy) out << ' ' << v;
    out << '\n';
}

}  // namespace

int main(int argc, char **argv) {
    if (argc != 3) {
        std::cerr << "usage: ompl_native INPUT OUTPUT\n";
        return 2;
    }
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
    try {
        std::ifstream in(argv[1]);
        if (!in) throw std::runtime_error(std::string("cannot read ") + argv[1]);
        expect(in, "derrt-ompl-native");
        if (next<int>(in, "format version") != 1) throw std::runtime_error("unknown format version");
        expect(in, "instances");
        std::vector<Instance> instances(next<int>(in, "instance count"));
        for (auto &s : instances) s = readInstance(in);
        expect(in, "runs");
        int n = next<int>(in, "run count");
        std::ofstream out(argv[2]);
        for (int i = 0; i < n; ++i) {
            int k = next<int>(in, "instance index");
            std::string planner = next<std::string>(in, "planner"), budget = next<std::string>(in, "budget");
            double amount = next<double>(in, "amount");
            unsigned seed = next<unsigned>(in, "seed");
            if (k < 0 || k >= (int)instances.size()) throw std::runtime_error("bad input: instance index");
            run(instances[k], planner, budget, amount, seed, i, out);
            out.flush();
        }
    } catch (const std::exception &e) {
        std::cerr << "ompl_native: " << e.what() << '\n';
        return 1;
    }
    return 0;
}
