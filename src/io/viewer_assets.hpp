#pragma once
// The viewer's inlined files. Defined by the source CMake generates from viewer/ and
// the three npm package (viewer/embed.mjs) when KINOJGM_VIEWER is on. Private.

#include <string>

namespace kinojgm {
namespace detail {

std::string viewerTemplateHtml();  // viewer/template.html, with @KV_...@ placeholders
std::string viewerScriptJs();      // viewer/viewer.js
std::string viewerThreeJs();       // three/build/three.module.min.js
std::string viewerOrbitControlsJs();  // three/examples/jsm/controls/OrbitControls.js
std::string viewerThreeVersion();  // the three package's version

}  // namespace detail
}  // namespace kinojgm
