#pragma once
// Asset families: meshes that are variants of one asset (numbered or lettered variants,
// LODs, left/right copies, animation poses). Splits are drawn per family so no family is
// in two splits, and near-duplicates are only looked for inside a family.
#include <string>

namespace treemesh {

struct Family {
  std::string key;           // "PACKAGE:DIR/STEM", e.g. "0ad-data:structural/kart_s_wall"
  bool one_per_family = false;  // keep a single mesh (MegaGlest unit poses)
  int preference = 1;        // among one_per_family meshes the lowest wins (0: standing pose)
};

// The family of a mesh at `rel_path` (relative to its package folder, '/' separated).
// Rules: lower-case file stem cut at its first '.', then trailing variant tokens are removed
// repeatedly ("_2", "-b", "_low", "_lod1", "_left", "_var3", trailing digits); the parent
// folder is kept so equal names in different folders differ, except:
//  - MegaGlest ".../units/NAME/...": one family per unit, one mesh kept (its poses);
//  - SuperTuxKart "karts/NAME/...": one family per kart (body, wheels, lights).
// [O(|path|)]
Family family_of(const std::string& package, const std::string& rel_path);

// The stem with variant suffixes removed ("Wall_B2.dae.cached" -> "wall"). [O(|stem|)]
std::string family_stem(const std::string& filename);

}  // namespace treemesh
