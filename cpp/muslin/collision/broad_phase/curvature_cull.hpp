#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "muslin/collision/broad_phase/bvh.hpp"
#include "muslin/collision/broad_phase/traversal.hpp"
#include "muslin/collision/narrow_phase/mesh_primitives.hpp"
#include "muslin/common/parallel.hpp"
#include "muslin/common/types.hpp"

namespace muslin {

/// Self-collision culling by curvature (Volino & Magnenat-Thalmann 1994; Provot 1997), on the nodes
/// of a cloth hierarchy: a node's region (the triangles below it) cannot touch itself when
///   1. it is a topological disk (connected, manifold, Euler characteristic 1, one boundary loop:
///      topology only, found once at construction);
///   2. all its triangle normals lie within kFlatAngle of one axis c (a normal cone, bounded by a box
///      of unit normals per node, refitted bottom-up with the tree; over a swept step x0 -> x1 the
///      normal n(t) = (1-t)^2 N0 + 2t(1-t) M/2 + t^2 N1 of the linearly moving triangle is a positive
///      combination of N0, M, N1, so their directions bound it at every instant);
///   3. its boundary loop, projected onto the plane normal to c, is a simple curve throughout the
///      step, with `clearance` between segments that do not share a vertex (the contour condition).
/// Then the projection along c maps the region one-to-one onto the plane (a local homeomorphism of
/// a disk, injective on the boundary), so the region is a height field over it: no two of its
/// features can cross or meet through it (Volino's theorem).  The clearance keeps in-plane contacts
/// across a notch of the contour (two arms of a U within `clearance`) from being culled; contour
/// segments that were that close in the rest shape already are neighbours, not a notch (a straight
/// border of 5 mm cells under a 5.4 mm clearance), and need only stay apart.  What a flat
/// region can still hold is in-plane proximity of neighbouring features (their rest neighbours, or
/// features pressed together in the plane by compression); those contacts never cross and the
/// cloth-cloth response leaves the rest-close ones out anyway.
///
/// Two overlapping nodes a and b whose regions are disks are skipped together when their union is
/// such a region: the two disks meet along one boundary arc and nowhere else (then the union is a
/// disk, its loop the two loops less the arc), the union of their normal boxes passes the cone test
/// and the union's loop the contour test.  That takes the seams between flat siblings, which every
/// overlap test otherwise follows down to adjacent leaves, and which dominate a self traversal of a
/// tube or any cloth too curved to be culled whole.
///
/// No feature pair is tested twice regardless: the detector tests each vertex-triangle and edge-edge
/// pair only in its owner triangle pair (detector.cpp, in the spirit of the representative triangles
/// of Curtis, Tamstorf, Manocha 2008), and a culled pair's features both lie in the culled region.
class CurvatureCull final {
public:
    /// Regions whose normals stay within 60 degrees of one axis count as flat: a contact across a flat
    /// region then spans at most 1 / cos 60 = 2 times its distance along the cloth, so what the cull
    /// skips are neighbours in the cloth's own plane.  Volino's theorem holds to 90 degrees; 45 (the
    /// former value) let wavy layers of a piled ribbon repel their own 2-ring neighbours (docs/benchmarks.md).
    static constexpr double kFlatCos = 0.5;
    /// Nodes with a longer boundary loop are never culled (their children may be): the contour test
    /// costs about n log n in the loop's length.
    static constexpr Index kMaxContour = 4096;
    /// Contour segments within this many clearances of each other at rest are neighbours: the
    /// in-plane span of a flat region's contacts (1 / cos 60 = 2) over the strain limit's 10%
    /// compression, the rest neighbours it holds inside as well.
    static constexpr double kRestNeighbour = 2.0 / 0.9;
    /// The contour test's cost per segment, in BV tests (work estimate unit; measured on the dress).
    static constexpr std::int64_t kContourSegmentWork = 1;

    /// Topology of every node of `bvh` (built over `primitives`' triangles), then normals at the
    /// rest shape, which the contour test reads for neighbours (kRestNeighbour).
    CurvatureCull(const Bvh& bvh, const MeshPrimitives& primitives, ConstRefX3 rest);

    /// Normal bounds of every node over x0 -> x1 (x1 == x0 for static volumes), and the positions
    /// the contour test reads.
    void refit(ConstRefX3 x0, ConstRefX3 x1, const Parallelism& par = {});

    /// True if node n's region cannot touch itself (conditions 1-3 above) at the refitted positions.
    /// Pure: safe to call from several threads at once.  `work`, where given, grows by the cost of
    /// the verdict in the traversal's unit (kContourSegmentWork per contour segment tested).
    bool region_is_flat(Index node, double clearance, std::int64_t* work = nullptr) const;
    /// The same for the union of the regions of two distinct nodes with disjoint triangles:
    /// PairCull::skip if it is a disk passing conditions 2-3; PairCull::test_below if the two share at
    /// most one vertex (nor can any pair of their descendants then be such a disk); PairCull::test
    /// otherwise.  Pure; `work` as for region_is_flat.
    PairCull union_verdict(Index a, Index b, double clearance, std::int64_t* work = nullptr) const;
    /// Both tests with `clearance`, for a self traversal.  The RegionCull refers to this object.
    RegionCull culling(double clearance) const;

    Index num_vertices() const { return m_bvh.num_vertices(); }
    /// Nodes of the hierarchy it was built for.
    Index num_nodes() const { return static_cast<Index>(m_normals.size()); }
    /// Nodes whose region is a disk with a contour of at most kMaxContour segments (tests, stats).
    Index num_disk_nodes() const;
    /// The node's boundary loop (vertex ids, in order), empty if it is not a disk.
    std::vector<Index> contour(Index node) const;
    /// Lower bound on cos(angle) between the node's normals and its cone axis where positive;
    /// <= 0 (-1 for a node without normals): no cone narrower than 90 degrees is known to hold them.
    double cone_cos(Index node) const;

private:
    using NormalBox = std::array<double, 6>;  ///< lo xyz, hi xyz of unit normals
    void find_disks(const MeshPrimitives& primitives);
    static Vec3 axis(const NormalBox& box, double* cos_bound);
    /// Condition 3 for a loop of m vertex ids projected along the unit axis c.
    bool contour_stays_simple(const Index* loop, Index m, const Vec3& c, double clearance) const;
    /// Whether segments ab and cd (vertex ids) were within kRestNeighbour clearances at rest.
    bool rest_neighbours(Index a, Index b, Index c, Index d, double clearance) const;

    const Bvh& m_bvh;
    std::vector<NormalBox> m_normals;          ///< per node
    std::vector<Index> m_contour_offsets{0};   ///< per node: CSR range into m_contour_vertices
    std::vector<Index> m_contour_vertices;
    std::vector<Index> m_sorted_contours;      ///< per node: its loop's vertex ids in increasing order
    MatX3 m_rest, m_x0, m_x1;
    bool m_static = true;  ///< x1 == x0: no motion over the step
};

}  // namespace muslin
