// The rig fields the inspector shows, grouped by component as docs/rig.md groups them, with
// the kind of control each gets. The server validates every value (docs/rig.md ranges); the
// slider ranges here are only where a drag goes, and numeric entry takes any value.
export const GENERAL = [
  { name: "color", kind: "color", def: [1, 1, 1] },
  { name: "intensity", kind: "number", def: 1, min: 0, max: 100, step: 0.1 },
  { name: "exposure", kind: "number", def: 0, min: -8, max: 8, step: 0.05 },
  { name: "diffuse", kind: "number", def: 1, min: 0, max: 2, step: 0.01 },
  { name: "specular", kind: "number", def: 1, min: 0, max: 2, step: 0.01 },
  { name: "position", kind: "vec3", def: [0, 0, 0], min: -20, max: 20, step: 0.05 },
  { name: "aim", kind: "vec3", def: [0, 0, -1], min: -20, max: 20, step: 0.05 },
  { name: "up", kind: "vec3", def: [0, 1, 0], min: -1, max: 1, step: 0.01 },
  { name: "size", kind: "vec2", def: [1, 1], min: 0.01, max: 10, step: 0.01, types: ["rect"] },
  { name: "environment_color", kind: "color", def: [1, 1, 1], types: ["dome"] },
  { name: "environment", kind: "text", def: "", types: ["dome"] },
];

/** A blocker's fields (docs/rig.md, "Blockers"): each blocker in the list gets these controls. */
export const BLOCKER = [
  { name: "name", kind: "text", def: "" },
  { name: "center", kind: "vec3", def: [0, 1, 0], step: 0.05 },
  { name: "xaxis", kind: "vec3", def: [1, 0, 0], step: 0.05 },
  { name: "yaxis", kind: "vec3", def: [0, 1, 0], step: 0.05 },
  { name: "width", kind: "number", def: 0.25, min: 0.01, max: 5, step: 0.01 },
  { name: "height", kind: "number", def: 0.25, min: 0.01, max: 5, step: 0.01 },
  { name: "wedge", kind: "number", def: 0.05, min: 0, max: 1, step: 0.01 },
  { name: "hedge", kind: "number", def: 0.05, min: 0, max: 1, step: 0.01 },
  { name: "roundness", kind: "number", def: 1, min: 0, max: 1, step: 0.01 },
];

const ALL = ["spot", "omni", "distant", "rect", "dome"];
export const COMPONENTS = [
  { name: "shape", types: ["spot", "distant"], fields: [
    { name: "width", kind: "number", def: 0.414, min: 0.01, max: 3, step: 0.01 },
    { name: "height", kind: "number", def: 0.414, min: 0.01, max: 3, step: 0.01 },
    { name: "wedge", kind: "number", def: 0.1, min: 0, max: 1, step: 0.01 },
    { name: "hedge", kind: "number", def: 0.1, min: 0, max: 1, step: 0.01 },
    { name: "roundness", kind: "number", def: 1, min: 0, max: 1, step: 0.01 },
    { name: "shearx", kind: "number", def: 0, min: -2, max: 2, step: 0.01 },
    { name: "sheary", kind: "number", def: 0, min: -2, max: 2, step: 0.01 },
    { name: "beamdistribution", kind: "number", def: 0, min: 0, max: 8, step: 0.1 },
  ] },
  { name: "z range", types: ["spot", "omni", "distant", "rect"], fields: [
    { name: "cuton", kind: "number", def: 0, min: 0, max: 50, step: 0.05 },
    { name: "cutoff", kind: "number", def: 1e30, min: 0, max: 50, step: 0.05 },
    { name: "nearedge", kind: "number", def: 0, min: 0, max: 10, step: 0.05 },
    { name: "faredge", kind: "number", def: 0, min: 0, max: 10, step: 0.05 },
  ] },
  { name: "falloff", types: ["spot", "omni", "rect"], fields: [
    { name: "falloff", kind: "number", def: 2, min: 0, max: 4, step: 0.05 },
    { name: "falloffdist", kind: "number", def: 1, min: 0.01, max: 20, step: 0.05 },
    { name: "maxintensity", kind: "number", def: 1, min: 0.01, max: 100, step: 0.1 },
  ] },
  { name: "barn doors", types: ["spot", "distant"], fields: [
    { name: "barnleft", kind: "number", def: 1, min: -1, max: 2, step: 0.01 },
    { name: "barnright", kind: "number", def: 1, min: -1, max: 2, step: 0.01 },
    { name: "barntop", kind: "number", def: 1, min: -1, max: 2, step: 0.01 },
    { name: "barnbottom", kind: "number", def: 1, min: -1, max: 2, step: 0.01 },
    { name: "barnsoftness", kind: "number", def: 0.05, min: 0, max: 1, step: 0.01 },
  ] },
  { name: "cookie", types: ["spot", "distant"], fields: [{ name: "cookie", kind: "text", def: "" }] },
  { name: "noise", types: ["spot", "omni", "distant"], fields: [
    { name: "noiseamp", kind: "number", def: 0, min: 0, max: 1, step: 0.01 },
    { name: "noisefreq", kind: "number", def: 4, min: 0, max: 32, step: 0.1 },
    { name: "noiseoffset", kind: "vec2", def: [0, 0], min: -10, max: 10, step: 0.05 },
  ] },
  { name: "blockers", types: ["spot", "omni", "distant", "rect"], fields: [{ name: "blockers", kind: "blockers", def: [] }] },
  { name: "shadow", types: ["spot", "omni", "distant", "rect"], fields: [
    { name: "shadow", kind: "flag", def: false },
    { name: "shadowcolor", kind: "color", def: [0, 0, 0] },
    { name: "shadowmode", kind: "choice", def: "raytrace", choices: ["raytrace", "map"] },
    { name: "shadowwhilemoving", kind: "choice", def: "last", choices: ["last", "none"] },
    { name: "shadowradius", kind: "number", def: 0, min: 0, max: 2, step: 0.01, types: ["spot", "omni"] },
    { name: "shadowangle", kind: "number", def: 0, min: 0, max: 90, step: 0.05, types: ["distant"] },
    { name: "shadowsamples", kind: "integer", def: 64, min: 1, max: 4096, step: 1 },
    { name: "shadowblur", kind: "number", def: 0.01, min: 0, max: 0.5, step: 0.005, types: ["spot", "omni", "distant"] },
    { name: "shadowbias", kind: "number", def: 0.01, min: 0, max: 1, step: 0.005, types: ["spot", "omni", "distant"] },
    { name: "shadowmapres", kind: "integer", def: 1024, min: 64, max: 8192, step: 64, types: ["spot", "omni", "distant"] },
    { name: "shadoworigin", kind: "vec3", def: [0, 0, 0], step: 0.05, types: ["spot", "omni", "rect"] },
    { name: "shadownoncasters", kind: "links", def: [] },
    { name: "shadowfrom", kind: "light", def: "" },
  ] },
  { name: "linking", types: ALL, fields: [
    { name: "include", kind: "links", def: [] },
    { name: "exclude", kind: "links", def: [] },
  ] },
];
