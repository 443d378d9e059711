#include "physics_world.hpp"

#include <BulletCollision/CollisionDispatch/btSimulationIslandManager.h>
#include <BulletCollision/CollisionShapes/btConvexHullShape.h>
#include <btBulletDynamicsCommon.h>

#include <algorithm>
#include <cmath>
#include <new>

#include "grasplab/core/eigen.hpp"

namespace grasplab::sim {
namespace {

btVector3 bt(const Eigen::Vector3d& v) {
  return btVector3(btScalar(v.x()), btScalar(v.y()), btScalar(v.z()));
}
Eigen::Vector3d eig(const btVector3& v) {
  return {v.x(), v.y(), v.z()};
}
btTransform bt(const Eigen::Isometry3d& t) {
  const Eigen::Quaterniond q(t.linear());
  return btTransform(
      btQuaternion(btScalar(q.x()), btScalar(q.y()), btScalar(q.z()), btScalar(q.w())),
      bt(Eigen::Vector3d(t.translation())));
}
Eigen::Isometry3d eig(const btTransform& t) {
  const btQuaternion q = t.getRotation();
  Eigen::Isometry3d e = Eigen::Isometry3d::Identity();
  e.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
  e.translation() = eig(t.getOrigin());
  return e;
}
Eigen::Isometry3d translation(const Eigen::Vector3d& v) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = v;
  return t;
}

enum class BodyKind { kTable, kFloor, kObject, kFinger, kPalm };

// What a Bullet body is, reachable from its user pointer.
struct BodyInfo {
  BodyKind kind = BodyKind::kObject;
  int object = -1;                    // kObject: object index
  int part_body = -1;                 // kObject: index into ObjectEntry::bodies
  int arm = -1;                       // kFinger / kPalm
  int finger = -1;                    // kFinger: 0 = +y, 1 = -y
  std::vector<float> child_friction;  // per compound child
  float friction = 0.8f;              // when no child list
};

float friction_of(const btCollisionObjectWrapper* w, int index) {
  const auto* info = static_cast<const BodyInfo*>(w->getCollisionObject()->getUserPointer());
  if (!info) return float(w->getCollisionObject()->getFriction());
  if (index >= 0 && index < static_cast<int>(info->child_friction.size()))
    return info->child_friction[index];
  return info->friction;
}

// Regional friction: each compound child carries its own coefficient; the
// pair's coefficient is the product, as Bullet combines materials.
bool contact_added(btManifoldPoint& cp, const btCollisionObjectWrapper* w0, int, int index0,
                   const btCollisionObjectWrapper* w1, int, int index1) {
  cp.m_combinedFriction = std::min(10.0f, friction_of(w0, index0) * friction_of(w1, index1));
  return true;
}

struct OwnedShapes {
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
};

double shape_volume(const CollisionShape& s) {
  switch (s.kind) {
    case ShapeKind::kBox:
      return 8 * s.half_extents.x * s.half_extents.y * s.half_extents.z;
    case ShapeKind::kCylinder:
      return 3.14159 * s.radius * s.radius * s.height;
    case ShapeKind::kSphere:
      return 4.18879 * s.radius * s.radius * s.radius;
    case ShapeKind::kConvexHull: {
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
      for (const Vec3& p : s.hull_points) {
        lo = lo.cwiseMin(to_eigen(p));
        hi = hi.cwiseMax(to_eigen(p));
      }
      return s.hull_points.empty() ? 0.0 : 0.5 * (hi - lo).prod();
    }
  }
  return 0;
}

Eigen::Vector3d shape_centre(const CollisionShape& s) {
  if (s.kind != ShapeKind::kConvexHull || s.hull_points.empty()) return to_eigen(s.local.position);
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const Vec3& p : s.hull_points) c += to_eigen(p);
  return c / double(s.hull_points.size());
}

std::unique_ptr<btCollisionShape> make_shape(const CollisionShape& s) {
  constexpr btScalar kMargin = 0.001f;
  std::unique_ptr<btCollisionShape> out;
  switch (s.kind) {
    case ShapeKind::kBox:
      out = std::make_unique<btBoxShape>(bt(to_eigen(s.half_extents)));
      break;
    case ShapeKind::kCylinder:
      out = std::make_unique<btCylinderShapeZ>(
          btVector3(btScalar(s.radius), btScalar(s.radius), btScalar(s.height / 2)));
      break;
    case ShapeKind::kSphere:
      out = std::make_unique<btSphereShape>(btScalar(s.radius));
      break;
    case ShapeKind::kConvexHull: {
      auto hull = std::make_unique<btConvexHullShape>();
      for (const Vec3& p : s.hull_points) hull->addPoint(bt(to_eigen(p)), false);
      hull->setMargin(kMargin);  // before the cached AABB is computed
      hull->recalcLocalAabb();
      out = std::move(hull);
      break;
    }
  }
  if (s.kind != ShapeKind::kSphere) out->setMargin(kMargin);
  return out;
}

// Local frame of a shape inside a part: hull points are already in the
// part frame, the other primitives sit at `local`.
Eigen::Isometry3d shape_local(const CollisionShape& s) {
  return s.kind == ShapeKind::kConvexHull ? Eigen::Isometry3d::Identity() : to_isometry(s.local);
}

// Simulation islands joined by touching bodies only. Bullet joins every pair
// whose bounding boxes overlap (broadphase pairs), and on a table of objects
// a few centimetres apart those chains joined everything into one island: one
// body that never rests (a toy truck's wheels, a finger) kept all objects
// awake and solved on every step. Here two bodies share an island when their
// contact manifold has a point within Bullet's contact processing threshold
// (before they actually touch) or when a constraint joins them, which Bullet
// adds itself. A moving finger still wakes what it comes near: its manifold
// with the sleeping object gets points before the contact.
class ContactIslandManager final : public btSimulationIslandManager {
 public:
  void updateActivationState(btCollisionWorld* world, btDispatcher* dispatcher) override {
    // the island tags, as Bullet numbers them: dynamic bodies only
    int index = 0;
    btCollisionObjectArray& bodies = world->getCollisionObjectArray();
    for (int i = 0; i < bodies.size(); ++i) {
      btCollisionObject* o = bodies[i];
      if (!o->isStaticOrKinematicObject()) o->setIslandTag(index++);
      o->setCompanionId(-1);
      o->setHitFraction(btScalar(1));
    }
    initUnionFind(index);
    for (int m = 0; m < dispatcher->getNumManifolds(); ++m) {
      const btPersistentManifold* man = dispatcher->getManifoldByIndexInternal(m);
      if (man->getNumContacts() == 0) continue;
      const btCollisionObject* a = man->getBody0();
      const btCollisionObject* b = man->getBody1();
      if (a->mergesSimulationIslands() && b->mergesSimulationIslands())
        getUnionFind().unite(a->getIslandTag(), b->getIslandTag());
    }
  }
};

// btDiscreteDynamicsWorld with the contact-joined islands above. The base
// class owns its island manager and frees it with btAlignedFree.
class TableWorld final : public btDiscreteDynamicsWorld {
 public:
  TableWorld(btDispatcher* dispatcher, btBroadphaseInterface* broadphase,
             btConstraintSolver* solver, btCollisionConfiguration* config)
      : btDiscreteDynamicsWorld(dispatcher, broadphase, solver, config) {
    if (m_ownsIslandManager) {
      m_islandManager->~btSimulationIslandManager();
      btAlignedFree(m_islandManager);
    }
    void* mem = btAlignedAlloc(sizeof(ContactIslandManager), 16);
    m_islandManager = new (mem) ContactIslandManager;
    m_ownsIslandManager = true;
  }
};

// N m, per axle; a toy truck pushed at 5 cm/s still rolls on for more than
// 5 cm, and one placed with a small kick stops rolling within seconds (at
// 2e-5 the truck of scene seed 10 rolled 11 cm and stayed awake 15 s).
constexpr double kAxleFrictionTorque = 1e-4;

}  // namespace

struct PhysicsWorld::Impl {
  TableGeometry table;
  PhysicsConfig config;
  GripperGeometry gripper_geom;

  btDefaultCollisionConfiguration collision_config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  std::unique_ptr<btDiscreteDynamicsWorld> world;

  std::vector<std::unique_ptr<btCollisionShape>> shapes;  // every shape we own
  std::vector<std::unique_ptr<btMotionState>> motion_states;
  std::vector<std::unique_ptr<BodyInfo>> infos;
  std::unique_ptr<btRigidBody> table_body, floor_body;

  struct PartBody {
    std::vector<int> parts;  // PartSpec indices merged into this body
    std::unique_ptr<btRigidBody> body;
    Eigen::Isometry3d body_in_object = Eigen::Isometry3d::Identity();  // at assembly
    std::unique_ptr<btTypedConstraint> constraint;  // to the root body; null for the root
    bool fragile = false;
    double crush_force = 0;
    int crush_steps = 0;
    bool broken = false;
    bool detachable = false;
    bool detached = false;
    double finger_force = 0;  // N this step
    // pose when it last counted as motion (scene version): changes below
    // 0.5 mm / 0.25 degrees (jitter of a body Bullet keeps awake, e.g. one
    // touching a never-sleeping finger) are not a visible change
    btTransform seen = btTransform::getIdentity();
  };
  struct ObjectEntry {
    ObjectSpec spec;
    std::vector<PartBody> bodies;  // [0] = root
    // part index -> (body index, part frame in that body's frame)
    std::vector<std::pair<int, Eigen::Isometry3d>> part_in_body;
    ObjectObservation obs;
  };
  std::vector<ObjectEntry> objects;

  struct Gripper {
    std::unique_ptr<btRigidBody> palm;
    std::array<std::unique_ptr<btRigidBody>, 2> fingers;
    std::array<std::unique_ptr<btGeneric6DofSpring2Constraint>, 2> slides;
    Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
    bool moved = true;
    GripperState state;
  };
  std::array<Gripper, 2> grippers;

  double sim_time = 0;
  std::string fault;
  bool motion = true;
  bool quiet = false;  // the last step had no gripper contact

  Impl(const TableGeometry& t, const PhysicsConfig& c) : table(t), config(c) {
    dispatcher = std::make_unique<btCollisionDispatcher>(&collision_config);
    if (c.contact_islands)
      world =
          std::make_unique<TableWorld>(dispatcher.get(), &broadphase, &solver, &collision_config);
    else
      world = std::make_unique<btDiscreteDynamicsWorld>(dispatcher.get(), &broadphase, &solver,
                                                        &collision_config);
    world->setGravity(btVector3(0, 0, -9.81f));
    world->getSolverInfo().m_numIterations = c.solver_iterations;
    world->getSolverInfo().m_splitImpulse = 1;
    // Two friction directions per contact: a finger pad touching a ball has a
    // single contact point, and one direction alone lets it slide out.
    world->getSolverInfo().m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
    gContactAddedCallback = contact_added;
    build_static();
    for (int a = 0; a < 2; ++a) build_gripper(a);
  }

  ~Impl() {
    // constraints before bodies, bodies before shapes
    for (ObjectEntry& o : objects)
      for (PartBody& b : o.bodies)
        if (b.constraint) world->removeConstraint(b.constraint.get());
    for (Gripper& g : grippers)
      for (auto& s : g.slides)
        if (s) world->removeConstraint(s.get());
    for (int i = world->getNumCollisionObjects() - 1; i >= 0; --i)
      world->removeCollisionObject(world->getCollisionObjectArray()[i]);
  }

  BodyInfo* new_info(BodyKind kind) {
    infos.push_back(std::make_unique<BodyInfo>());
    infos.back()->kind = kind;
    return infos.back().get();
  }

  btCollisionShape* own(std::unique_ptr<btCollisionShape> s) {
    shapes.push_back(std::move(s));
    return shapes.back().get();
  }

  std::unique_ptr<btRigidBody> make_body(double mass, btCollisionShape* shape,
                                         const Eigen::Isometry3d& pose, BodyInfo* info) {
    btVector3 inertia(0, 0, 0);
    if (mass > 0) shape->calculateLocalInertia(btScalar(mass), inertia);
    motion_states.push_back(std::make_unique<btDefaultMotionState>(bt(pose)));
    btRigidBody::btRigidBodyConstructionInfo ci(btScalar(mass), motion_states.back().get(), shape,
                                                inertia);
    auto body = std::make_unique<btRigidBody>(ci);
    body->setUserPointer(info);
    body->setFriction(info->friction);
    return body;
  }

  void build_static() {
    const double cx = 0.5 * (table.x_near + table.x_far), cy = 0.5 * (table.y_left + table.y_right);
    const Eigen::Vector3d half(0.5 * (table.x_far - table.x_near),
                               0.5 * (table.y_left - table.y_right), 0.5 * table.thickness);
    BodyInfo* ti = new_info(BodyKind::kTable);
    ti->friction = 0.6f;
    auto* box = own(std::make_unique<btBoxShape>(bt(half)));
    table_body = make_body(0, box, translation({cx, cy, table.top_z - half.z()}), ti);
    table_body->setCollisionFlags(table_body->getCollisionFlags() |
                                  btCollisionObject::CF_CUSTOM_MATERIAL_CALLBACK);
    world->addRigidBody(table_body.get());
    BodyInfo* fi = new_info(BodyKind::kFloor);
    fi->friction = 0.6f;
    auto* plane = own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0));
    floor_body = make_body(0, plane, Eigen::Isometry3d::Identity(), fi);
    world->addRigidBody(floor_body.get());
  }

  // Finger frame of finger k in the tool frame at a given opening.
  static Eigen::Isometry3d finger_in_tool(int k, double opening) {
    return translation({0, (k == 0 ? 1 : -1) * opening / 2, 0});
  }

  void build_gripper(int a) {
    Gripper& g = grippers[a];
    const GripperGeometry& gg = gripper_geom;
    // palm: a kinematic box behind the fingers; body frame = tool frame
    auto palm_shape = std::make_unique<btCompoundShape>();
    const double palm_len = 0.08;
    palm_shape->addChildShape(
        bt(translation({gg.palm_front_x - palm_len / 2, 0, 0})),
        own(std::make_unique<btBoxShape>(btVector3(btScalar(palm_len / 2), 0.045f, 0.025f))));
    BodyInfo* pi = new_info(BodyKind::kPalm);
    pi->arm = a;
    pi->friction = 0.8f;
    const Eigen::Isometry3d start =
        translation({0.4, a == 0 ? 0.4 : -0.4, 1.2});  // parked until placed
    g.palm = make_body(0, own(std::move(palm_shape)), start, pi);
    g.palm->setCollisionFlags(g.palm->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
    g.palm->setActivationState(DISABLE_DEACTIVATION);
    world->addRigidBody(g.palm.get());
    g.target = start;
    for (int k = 0; k < 2; ++k) {
      const double s = k == 0 ? 1.0 : -1.0;
      auto fshape = std::make_unique<btCompoundShape>();
      const double x0 = gg.palm_front_x, x1 = gg.palm_front_x + gg.finger_length;
      fshape->addChildShape(bt(translation({0.5 * (x0 + x1), s * gg.finger_thickness / 2, 0})),
                            own(std::make_unique<btBoxShape>(btVector3(
                                btScalar(gg.finger_length / 2), btScalar(gg.finger_thickness / 2),
                                btScalar(gg.finger_height / 2)))));
      BodyInfo* fi = new_info(BodyKind::kFinger);
      fi->arm = a;
      fi->finger = k;
      fi->friction = 1.0f;
      g.fingers[k] = make_body(gg.finger_mass, own(std::move(fshape)),
                               start * finger_in_tool(k, kGripperMaxOpening), fi);
      g.fingers[k]->setActivationState(DISABLE_DEACTIVATION);
      g.fingers[k]->setCollisionFlags(g.fingers[k]->getCollisionFlags() |
                                      btCollisionObject::CF_CUSTOM_MATERIAL_CALLBACK);
      g.fingers[k]->setDamping(0.2f, 0.9f);
      world->addRigidBody(g.fingers[k].get());
      // slide along tool y, everything else locked; a servo with a force cap
      auto c = std::make_unique<btGeneric6DofSpring2Constraint>(
          *g.palm, *g.fingers[k], btTransform::getIdentity(), btTransform::getIdentity());
      const btScalar lo = k == 0 ? 0.0f : btScalar(-kGripperMaxOpening / 2);
      const btScalar hi = k == 0 ? btScalar(kGripperMaxOpening / 2) : 0.0f;
      c->setLinearLowerLimit(btVector3(0, lo, 0));
      c->setLinearUpperLimit(btVector3(0, hi, 0));
      c->setAngularLowerLimit(btVector3(0, 0, 0));
      c->setAngularUpperLimit(btVector3(0, 0, 0));
      c->enableMotor(1, true);
      c->setServo(1, true);
      c->setTargetVelocity(1, 0.12f);
      c->setMaxMotorForce(1, btScalar(g.state.force_limit));
      c->setServoTarget(1, btScalar(s * kGripperMaxOpening / 2));
      world->addConstraint(c.get(), true);
      g.slides[k] = std::move(c);
    }
    g.fingers[0]->setIgnoreCollisionCheck(g.fingers[1].get(), true);
  }

  int add_object(const ObjectSpec& spec, const Eigen::Isometry3d& pose) {
    const int index = static_cast<int>(objects.size());
    objects.emplace_back();
    ObjectEntry& o = objects.back();
    o.spec = spec;
    o.part_in_body.resize(spec.parts.size());
    // group parts: root body = part 0 + rigid non-fragile parts
    std::vector<std::vector<int>> groups(1, std::vector<int>{0});
    for (int p = 1; p < static_cast<int>(spec.parts.size()); ++p) {
      const PartSpec& ps = spec.parts[p];
      if (ps.joint == PartJoint::kRigid && !ps.fragile)
        groups[0].push_back(p);
      else
        groups.push_back({p});
    }
    for (std::size_t gi = 0; gi < groups.size(); ++gi) {
      const std::vector<int>& grp = groups[gi];
      // centre of mass of the group in object frame
      double mass = 0;
      Eigen::Vector3d com = Eigen::Vector3d::Zero();
      for (int p : grp) {
        const PartSpec& ps = spec.parts[p];
        const Eigen::Isometry3d part_pose = to_isometry(ps.pose_in_object);
        double vol = 0;
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (const CollisionShape& s : ps.shapes) {
          const double v = std::max(1e-9, shape_volume(s));
          vol += v;
          c += v * shape_centre(s);
        }
        if (vol > 0) c /= vol;
        com += ps.mass * (part_pose * c);
        mass += ps.mass;
      }
      if (mass > 0) com /= mass;
      if (gi == 0 && spec.has_com_override) com = to_eigen(spec.com);
      const Eigen::Isometry3d body_in_object = translation(com);
      auto compound = std::make_unique<btCompoundShape>();
      BodyInfo* info = new_info(BodyKind::kObject);
      info->object = index;
      info->part_body = static_cast<int>(gi);
      for (int p : grp) {
        const PartSpec& ps = spec.parts[p];
        const Eigen::Isometry3d part_in_body =
            body_in_object.inverse() * to_isometry(ps.pose_in_object);
        o.part_in_body[p] = {static_cast<int>(gi), part_in_body};
        for (const CollisionShape& s : ps.shapes) {
          compound->addChildShape(bt(part_in_body * shape_local(s)), own(make_shape(s)));
          info->child_friction.push_back(float(s.friction));
        }
      }
      info->friction = info->child_friction.empty() ? 0.8f : info->child_friction.front();
      PartBody pb;
      pb.parts = grp;
      pb.body_in_object = body_in_object;
      pb.body =
          make_body(std::max(mass, 1e-3), own(std::move(compound)), pose * body_in_object, info);
      pb.body->setCollisionFlags(pb.body->getCollisionFlags() |
                                 btCollisionObject::CF_CUSTOM_MATERIAL_CALLBACK);
      // m/s, rad/s below which a body may sleep (after 2 s). A wheel on its
      // axle rocks on its one or two contact points at up to ~0.3 rad/s
      // while the truck stands still (< 3 mm/s), so a wheel counts as at
      // rest below 0.5 rad/s (9 mm/s at its 18 mm radius).
      const bool wheel = gi > 0 && spec.parts[grp[0]].joint == PartJoint::kHinge;
      pb.body->setSleepingThresholds(0.03f, wheel ? 0.5f : 0.1f);
      pb.body->setDamping(0.05f, 0.3f);
      pb.body->setRollingFriction(0.0005f);
      pb.body->setSpinningFriction(0.0005f);
      world->addRigidBody(pb.body.get());
      if (gi > 0) {
        const PartSpec& ps = spec.parts[grp[0]];
        pb.fragile = ps.fragile;
        pb.crush_force = ps.crush_force;
        pb.detachable = ps.joint == PartJoint::kDetachable;
      }
      o.bodies.push_back(std::move(pb));
    }
    for (std::size_t gi = 1; gi < o.bodies.size(); ++gi) attach(o, static_cast<int>(gi));
    update_observation(index);
    motion = true;
    return index;
  }

  // Joins body gi of an object to its root with the constraint its part asks for.
  void attach(ObjectEntry& o, int gi) {
    PartBody& pb = o.bodies[gi];
    PartBody& root = o.bodies[0];
    const PartSpec& ps = o.spec.parts[pb.parts[0]];
    const Eigen::Isometry3d in_root = root.body_in_object.inverse() * pb.body_in_object;
    if (ps.joint == PartJoint::kHinge) {
      const Eigen::Vector3d axis_part = to_eigen(ps.hinge_axis).normalized();
      const Eigen::Isometry3d part_in_body = o.part_in_body[pb.parts[0]].second;
      const Eigen::Vector3d pivot_body = part_in_body.translation();
      const Eigen::Vector3d axis_body = part_in_body.linear() * axis_part;
      const Eigen::Vector3d pivot_root = in_root * pivot_body;
      const Eigen::Vector3d axis_root = in_root.linear() * axis_body;
      auto h = std::make_unique<btHingeConstraint>(*root.body, *pb.body, bt(pivot_root),
                                                   bt(pivot_body), bt(axis_root), bt(axis_body));
      // Axle friction: a motor holding zero speed with at most this torque.
      // Without it a wheel resting on the table creeps (solver noise has
      // nothing to stop it), and a creeping truck never sleeps and changes
      // the picture on every frame. A push still sends the truck rolling on.
      h->enableAngularMotor(true, 0, btScalar(kAxleFrictionTorque * config.time_step));
      pb.constraint = std::move(h);
    } else {
      auto f = std::make_unique<btFixedConstraint>(*root.body, *pb.body, bt(in_root),
                                                   btTransform::getIdentity());
      if (ps.joint == PartJoint::kDetachable)
        f->setBreakingImpulseThreshold(btScalar(ps.break_force * config.time_step));
      pb.constraint = std::move(f);
    }
    world->addConstraint(pb.constraint.get(), true);
  }

  void detach(ObjectEntry& o, int gi) {
    PartBody& pb = o.bodies[gi];
    if (!pb.constraint) return;
    world->removeConstraint(pb.constraint.get());
    pb.constraint.reset();
  }

  void set_body_pose(btRigidBody* b, const Eigen::Isometry3d& pose) {
    const btTransform t = bt(pose);
    b->setWorldTransform(t);
    b->setInterpolationWorldTransform(t);
    if (b->getMotionState()) b->getMotionState()->setWorldTransform(t);
    b->setLinearVelocity(btVector3(0, 0, 0));
    b->setAngularVelocity(btVector3(0, 0, 0));
    b->setInterpolationLinearVelocity(btVector3(0, 0, 0));
    b->setInterpolationAngularVelocity(btVector3(0, 0, 0));
    b->clearForces();
    b->activate(true);
    quiet = false;  // the next step solves with every iteration
  }

  void reset_object(int index, const Eigen::Isometry3d& pose) {
    ObjectEntry& o = objects[index];
    for (std::size_t gi = 0; gi < o.bodies.size(); ++gi) {
      PartBody& pb = o.bodies[gi];
      set_body_pose(pb.body.get(), pose * pb.body_in_object);
      if (gi > 0) {
        detach(o, static_cast<int>(gi));
        pb.broken = pb.detached = false;
        pb.crush_steps = 0;
        attach(o, static_cast<int>(gi));
      }
    }
    // purge stale contacts of the moved bodies
    for (PartBody& pb : o.bodies)
      world->getBroadphase()->getOverlappingPairCache()->cleanProxyFromPairs(
          pb.body->getBroadphaseHandle(), dispatcher.get());
    update_observation(index);
    motion = true;
  }

  // Exact lowest point (world z) of a body's compound shape, from the
  // support function of each convex child (an AABB is loose once rotated).
  static double lowest_point(const btRigidBody& body) {
    const btTransform& t = body.getWorldTransform();
    const auto* compound = static_cast<const btCompoundShape*>(body.getCollisionShape());
    double lowest = 1e9;
    for (int i = 0; i < compound->getNumChildShapes(); ++i) {
      const btTransform child = t * compound->getChildTransform(i);
      const auto* convex = static_cast<const btConvexShape*>(compound->getChildShape(i));
      const btVector3 down_local = child.getBasis().transpose() * btVector3(0, 0, -1);
      lowest = std::min<double>(lowest, (child * convex->localGetSupportingVertex(down_local)).z());
    }
    return lowest;
  }

  Eigen::Isometry3d object_pose(const ObjectEntry& o) const {
    return eig(o.bodies[0].body->getWorldTransform()) * o.bodies[0].body_in_object.inverse();
  }

  void update_observation(int index) {
    ObjectEntry& o = objects[index];
    ObjectObservation& obs = o.obs;
    PartBody& root = o.bodies[0];
    obs.pose = object_pose(o);
    obs.linear_velocity = eig(root.body->getLinearVelocity());
    obs.angular_speed = root.body->getAngularVelocity().length();
    double bottom = lowest_point(*root.body);
    for (std::size_t gi = 1; gi < o.bodies.size(); ++gi) {
      const PartBody& pb = o.bodies[gi];
      if (pb.broken || pb.detached) continue;
      bottom = std::min(bottom, lowest_point(*pb.body));
    }
    obs.bottom_z = bottom;
    obs.broken =
        std::any_of(o.bodies.begin(), o.bodies.end(), [](const PartBody& b) { return b.broken; });
    obs.detached =
        std::any_of(o.bodies.begin(), o.bodies.end(), [](const PartBody& b) { return b.detached; });
  }

  void place_gripper(int a, const Eigen::Isometry3d& tool, double opening) {
    Gripper& g = grippers[a];
    opening = std::clamp(opening, 0.0, kGripperMaxOpening);
    g.target = tool;
    set_body_pose(g.palm.get(), tool);
    for (int k = 0; k < 2; ++k)
      set_body_pose(g.fingers[k].get(), tool * finger_in_tool(k, opening));
    command_opening(a, opening);
    g.moved = true;
    motion = true;
  }

  void command_opening(int a, double opening) {
    Gripper& g = grippers[a];
    opening = std::clamp(opening, 0.0, kGripperMaxOpening);
    g.state.commanded_opening = opening;
    for (int k = 0; k < 2; ++k)
      g.slides[k]->setServoTarget(1, btScalar((k == 0 ? 1 : -1) * opening / 2));
  }

  void set_force_limit(int a, double n) {
    Gripper& g = grippers[a];
    g.state.force_limit = std::clamp(n, 1.0, 200.0);
    for (auto& s : g.slides) s->setMaxMotorForce(1, btScalar(g.state.force_limit));
  }

  bool finite_body(const btRigidBody* b, std::string& why, const std::string& name) const {
    const btVector3 p = b->getWorldTransform().getOrigin();
    const btVector3 v = b->getLinearVelocity(), w = b->getAngularVelocity();
    if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z()) ||
        !std::isfinite(v.length()) || !std::isfinite(w.length())) {
      why = "non-finite state in body " + name;
      return false;
    }
    if (v.length() > config.max_speed || w.length() > config.max_angular_speed ||
        p.length() > 50.0) {
      why = "body " + name + " exploded (speed " + std::to_string(v.length()) + " m/s)";
      return false;
    }
    return true;
  }

  bool step() {
    const double dt = config.time_step;
    for (Gripper& g : grippers) {
      g.palm->getMotionState()->setWorldTransform(bt(g.target));
      if (g.moved) motion = true;
      g.moved = false;
    }
    world->getSolverInfo().m_numIterations =
        quiet ? std::clamp(config.quiet_solver_iterations, 1, config.solver_iterations)
              : config.solver_iterations;
    world->stepSimulation(btScalar(dt), 0, btScalar(dt));
    sim_time += dt;
    bool next_quiet = true;

    // check for blow-ups
    for (const ObjectEntry& o : objects)
      for (const PartBody& pb : o.bodies)
        if (!finite_body(pb.body.get(), fault, o.spec.name)) return false;
    for (const Gripper& g : grippers)
      for (const auto& f : g.fingers)
        if (!finite_body(f.get(), fault, "finger")) return false;

    // reset per-step contact observations
    for (ObjectEntry& o : objects) {
      o.obs.touches_table = o.obs.touches_floor = false;
      o.obs.finger_contact = {};
      o.obs.finger_force = {};
      for (PartBody& pb : o.bodies) pb.finger_force = 0;
    }
    for (Gripper& g : grippers) {
      for (PadPressure& p : g.state.pads) p.fill(0.f);
      g.state.pad_force = {0, 0};
    }

    const int manifolds = dispatcher->getNumManifolds();
    for (int m = 0; m < manifolds; ++m) {
      btPersistentManifold* man = dispatcher->getManifoldByIndexInternal(m);
      const int n = man->getNumContacts();
      if (n == 0) continue;
      const auto* a = static_cast<const BodyInfo*>(man->getBody0()->getUserPointer());
      const auto* b = static_cast<const BodyInfo*>(man->getBody1()->getUserPointer());
      if (!a || !b) continue;
      // a gripper near anything (n > 0 means within the contact threshold,
      // before the touch) gets the full solver from the next step on
      if (a->kind == BodyKind::kFinger || b->kind == BodyKind::kFinger ||
          a->kind == BodyKind::kPalm || b->kind == BodyKind::kPalm)
        next_quiet = false;
      bool swapped = false;
      if (a->kind != BodyKind::kObject && b->kind == BodyKind::kObject) {
        std::swap(a, b);
        swapped = true;
      }
      if (a->kind != BodyKind::kObject) continue;
      ObjectEntry& o = objects[a->object];
      double force = 0;
      bool touching = false;
      for (int c = 0; c < n; ++c) {
        const btManifoldPoint& pt = man->getContactPoint(c);
        if (pt.getDistance() > 0.002f) continue;
        touching = true;
        const double f = pt.getAppliedImpulse() / dt;
        force += f;
        if (b->kind == BodyKind::kFinger) {
          // pressure cell of the contact on the finger pad
          const btVector3 on_finger = swapped ? pt.getPositionWorldOnA() : pt.getPositionWorldOnB();
          const btRigidBody* fb = grippers[b->arm].fingers[b->finger].get();
          const Eigen::Vector3d local = eig(fb->getWorldTransform().inverse() * on_finger);
          const double pad_x0 =
              gripper_geom.palm_front_x + gripper_geom.finger_length - gripper_geom.pad_length;
          // contacts a hair beyond the pad's border (margins, the tip's
          // edge) belong to the border cells
          const double u = std::clamp((local.x() - pad_x0) / gripper_geom.pad_length, -0.2, 1.2);
          const double v = std::clamp(
              (local.z() + gripper_geom.finger_height / 2) / gripper_geom.finger_height, -0.2, 1.2);
          if (u >= -0.15 && u <= 1.15 && v >= -0.15 && v <= 1.15) {
            const int row = std::clamp(int(u * kPadRows), 0, kPadRows - 1);
            const int col = std::clamp(int(v * kPadColumns), 0, kPadColumns - 1);
            grippers[b->arm].state.pads[b->finger][row * kPadColumns + col] += float(f);
          }
          grippers[b->arm].state.pad_force[b->finger] += f;
        }
      }
      if (!touching) continue;
      switch (b->kind) {
        case BodyKind::kTable:
          o.obs.touches_table = true;
          break;
        case BodyKind::kFloor:
          o.obs.touches_floor = true;
          break;
        case BodyKind::kFinger:
          o.obs.finger_contact[b->arm][b->finger] = true;
          o.obs.finger_force[b->arm][b->finger] += force;
          o.bodies[a->part_body].finger_force += force;
          break;
        default:
          break;
      }
    }

    // fragile parts break when squeezed; detachable parts when their weld broke
    for (ObjectEntry& o : objects) {
      for (std::size_t gi = 1; gi < o.bodies.size(); ++gi) {
        PartBody& pb = o.bodies[gi];
        if (pb.fragile && !pb.broken) {
          pb.crush_steps = pb.finger_force > pb.crush_force ? pb.crush_steps + 1 : 0;
          if (pb.crush_steps >= 3) {
            pb.broken = true;
            detach(o, static_cast<int>(gi));
          }
        }
        if (pb.detachable && !pb.detached && pb.constraint && !pb.constraint->isEnabled()) {
          pb.detached = true;
          detach(o, static_cast<int>(gi));
        }
      }
    }
    for (int i = 0; i < static_cast<int>(objects.size()); ++i) {
      update_observation(i);
      for (PartBody& pb : objects[i].bodies) {
        if (!pb.body->isActive()) continue;
        const btTransform& t = pb.body->getWorldTransform();
        const btScalar moved = (t.getOrigin() - pb.seen.getOrigin()).length();
        const btScalar turned = t.getRotation().angleShortestPath(pb.seen.getRotation());
        if (moved > btScalar(0.0005) || turned > btScalar(0.0044)) {
          motion = true;
          pb.seen = t;
        }
      }
    }
    for (int a = 0; a < 2; ++a) {
      Gripper& g = grippers[a];
      const Eigen::Isometry3d palm = eig(g.palm->getWorldTransform());
      const Eigen::Vector3d y = palm.linear().col(1);
      const Eigen::Vector3d p0 = eig(g.fingers[0]->getWorldTransform().getOrigin());
      const Eigen::Vector3d p1 = eig(g.fingers[1]->getWorldTransform().getOrigin());
      g.state.opening = std::clamp((p0 - p1).dot(y), 0.0, kGripperMaxOpening + 0.01);
      if (g.fingers[0]->getLinearVelocity().length() > 0.002f) motion = true;
    }
    quiet = next_quiet;
    return true;
  }
};

PhysicsWorld::PhysicsWorld(const TableGeometry& table, const PhysicsConfig& config)
    : impl_(std::make_unique<Impl>(table, config)) {}
PhysicsWorld::~PhysicsWorld() = default;

int PhysicsWorld::add_object(const ObjectSpec& spec, const Eigen::Isometry3d& pose) {
  return impl_->add_object(spec, pose);
}
int PhysicsWorld::object_count() const {
  return static_cast<int>(impl_->objects.size());
}
const ObjectSpec& PhysicsWorld::object_spec(int i) const {
  return impl_->objects[i].spec;
}
void PhysicsWorld::reset_object(int i, const Eigen::Isometry3d& pose) {
  impl_->reset_object(i, pose);
}

void PhysicsWorld::restore_parts(int index, const std::vector<PartState>& parts) {
  Impl::ObjectEntry& o = impl_->objects[index];
  for (const PartState& ps : parts) {
    for (std::size_t p = 0; p < o.spec.parts.size(); ++p) {
      if (o.spec.parts[p].name != ps.name) continue;
      const auto& [gi, part_in_body] = o.part_in_body[p];
      if (gi == 0) continue;  // root parts move with the object pose
      Impl::PartBody& pb = o.bodies[gi];
      impl_->set_body_pose(pb.body.get(), ps.pose * part_in_body.inverse());
      if (ps.broken || ps.detached) {
        impl_->detach(o, gi);
        pb.broken = ps.broken;
        pb.detached = ps.detached;
      }
    }
  }
  impl_->update_observation(index);
}

std::vector<PartState> PhysicsWorld::part_states(int index) const {
  const Impl::ObjectEntry& o = impl_->objects[index];
  std::vector<PartState> out;
  for (std::size_t p = 0; p < o.spec.parts.size(); ++p) {
    const auto& [gi, part_in_body] = o.part_in_body[p];
    const Impl::PartBody& pb = o.bodies[gi];
    PartState s;
    s.name = o.spec.parts[p].name;
    s.pose = eig(pb.body->getWorldTransform()) * part_in_body;
    s.broken = pb.broken;
    s.detached = pb.detached;
    out.push_back(std::move(s));
  }
  return out;
}

void PhysicsWorld::part_poses(int index, std::vector<Eigen::Isometry3d>& out) const {
  const Impl::ObjectEntry& o = impl_->objects[index];
  out.resize(o.spec.parts.size());
  for (std::size_t p = 0; p < o.spec.parts.size(); ++p) {
    const auto& [gi, part_in_body] = o.part_in_body[p];
    out[p] = eig(o.bodies[gi].body->getWorldTransform()) * part_in_body;
  }
}

void PhysicsWorld::set_tool_pose(Arm arm, const Eigen::Isometry3d& tool) {
  auto& g = impl_->grippers[static_cast<int>(arm)];
  if (!tool.isApprox(g.target, 1e-9)) g.moved = true;
  g.target = tool;
}
void PhysicsWorld::place_gripper(Arm arm, const Eigen::Isometry3d& tool, double opening) {
  impl_->place_gripper(static_cast<int>(arm), tool, opening);
}
void PhysicsWorld::command_opening(Arm arm, double o) {
  impl_->command_opening(static_cast<int>(arm), o);
}
void PhysicsWorld::set_force_limit(Arm arm, double n) {
  impl_->set_force_limit(static_cast<int>(arm), n);
}
const GripperState& PhysicsWorld::gripper(Arm arm) const {
  return impl_->grippers[static_cast<int>(arm)].state;
}
Eigen::Isometry3d PhysicsWorld::finger_pose(Arm arm, int finger) const {
  return eig(impl_->grippers[static_cast<int>(arm)].fingers[finger]->getWorldTransform());
}
const GripperGeometry& PhysicsWorld::gripper_geometry() const {
  return impl_->gripper_geom;
}
bool PhysicsWorld::step() {
  return impl_->step();
}
double PhysicsWorld::sim_time() const {
  return impl_->sim_time;
}
void PhysicsWorld::set_sim_time(double t) {
  impl_->sim_time = t;
}
const ObjectObservation& PhysicsWorld::observation(int i) const {
  return impl_->objects[i].obs;
}
const std::string& PhysicsWorld::fault() const {
  return impl_->fault;
}
int PhysicsWorld::awake_object_bodies() const {
  int n = 0;
  for (const Impl::ObjectEntry& o : impl_->objects)
    for (const Impl::PartBody& b : o.bodies)
      if (b.body && b.body->isActive()) ++n;
  return n;
}

bool PhysicsWorld::take_motion_flag() {
  const bool m = impl_->motion;
  impl_->motion = false;
  return m;
}

}  // namespace grasplab::sim
