// Status -> Python exception: kinojgm.Error and one subclass per status.
#include <array>
#include <map>

#include "common.hpp"

namespace kinojgm {
namespace python {
namespace {

std::map<Status, PyObject*>& exceptionTypes() {
  static std::map<Status, PyObject*> types;
  return types;
}

}  // namespace

void raise(Status s, const std::string& message) {
  auto it = exceptionTypes().find(s);
  PyObject* type = it == exceptionTypes().end() ? exceptionTypes().at(Status::kOk) : it->second;
  PyErr_SetString(type, message.empty() ? std::string(toString(s)).c_str() : message.c_str());
  throw py::error_already_set();
}

void registerErrors(py::module_& m) {
  // Base class, stored under kOk (never raised as such).
  PyObject* base = PyErr_NewExceptionWithDoc(
      "kinojgm.Error",
      "Base of every kinojgm error. .args[0] is the message of the C++ Status; the subclass names the status.",
      PyExc_RuntimeError, nullptr);
  m.add_object("Error", py::handle(base));
  exceptionTypes()[Status::kOk] = base;
  const std::array<Status, 12> statuses{Status::kNoPath,          Status::kTimeout,         Status::kStartInCollision,
                                        Status::kGoalInCollision, Status::kOutOfBounds,     Status::kInvalidArgument,
                                        Status::kInfeasible,      Status::kNotConverged,    Status::kMaxIterations,
                                        Status::kNumericalError,  Status::kIoError,         Status::kParseError};
  for (Status s : statuses) {
    const std::string name(toString(s));
    PyObject* bases = nullptr;
    // InvalidArgument is also a ValueError and IoError an OSError, so generic
    // Python handlers catch them too.
    if (s == Status::kInvalidArgument) {
      bases = PyTuple_Pack(2, base, PyExc_ValueError);
    } else if (s == Status::kIoError) {
      bases = PyTuple_Pack(2, base, PyExc_OSError);
    } else {
      bases = PyTuple_Pack(1, base);
    }
    const std::string qualified = "kinojgm." + name;
    const std::string doc = "kinojgm Status k" + name + ".";
    PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), doc.c_str(), bases, nullptr);
    Py_DECREF(bases);
    m.add_object(name.c_str(), py::handle(type));
    exceptionTypes()[s] = type;
  }
}

}  // namespace python
}  // namespace kinojgm
