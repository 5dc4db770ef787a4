// CesiumJS loading a Helio 3D Tiles tileset, driven by viewer/tests/cesium.test.mjs through
// window.cesiumTest. The test asserts; this only loads, counts, picks and reads pixels.
const Cesium = window.Cesium;
const t = { state: 'loading', error: null, version: Cesium.VERSION };
window.cesiumTest = t;

try {
  // Everything off that would fetch from Cesium ion or another server: imagery, terrain
  // (the default is the plain WGS 84 ellipsoid), geocoder, and the widgets that offer them.
  t.viewer = new Cesium.Viewer('cesium', {
    baseLayer: false, baseLayerPicker: false, geocoder: false, homeButton: false,
    sceneModePicker: false, navigationHelpButton: false, animation: false, timeline: false,
    fullscreenButton: false, infoBox: false, selectionIndicator: false,
    // Kept so the test can read the frame back after Cesium has drawn it.
    contextOptions: { webgl: { preserveDrawingBuffer: true } },
    // Frames only when something changed (tiles arriving, the camera): software WebGL drawing
    // 60 frames a second would take the CPU the test's two cores need.
    requestRenderMode: true, maximumRenderTimeChange: Infinity,
  });
  t.viewer.scene.globe.baseColor = Cesium.Color.DARKSLATEGRAY;
  // Frames drawn: a view counts as settled only after a frame drawn at it.
  t.frames = 0;
  t.viewFrame = 0;
  t.viewer.scene.postRender.addEventListener(() => { t.frames++; });
  t.state = 'ready';
} catch (e) {
  t.state = 'error';
  t.error = String(e && e.stack || e);
}

// Helio's contents carry no NORMAL attribute, and CesiumJS draws a glTF primitive without normals
// unlit (one flat colour). For a person to see the walls, this shades every face by its
// screen-space normal against a fixed light from above the viewer's left shoulder (fixed, so
// the picture does not depend on the clock's sun). Colour only: picking and metadata are Cesium's own.
const faceted = new Cesium.CustomShader({
  lightingModel: Cesium.LightingModel.UNLIT,
  fragmentShaderText: `
    void fragmentMain(FragmentInput fsInput, inout czm_modelMaterial material) {
      vec3 p = fsInput.attributes.positionEC;
      vec3 n = normalize(cross(dFdx(p), dFdy(p)));
      material.diffuse *= 0.45 + 0.55 * abs(dot(n, normalize(vec3(-0.4, 0.5, 0.75))));
    }`,
});

// Loads the tileset at `url`; the view is the caller's. Counts the tileset's
// events from the moment it exists.
t.load = async (url) => {
  const ev = { loaded: [], failed: [], allTilesLoaded: 0 };
  const tileset = await Cesium.Cesium3DTileset.fromUrl(url);
  tileset.customShader = faceted;
  tileset.tileLoad.addEventListener((tile) => ev.loaded.push(tile.content?.url ?? null));
  tileset.tileFailed.addEventListener((e) => ev.failed.push({ url: e.url, message: e.message }));
  tileset.allTilesLoaded.addEventListener(() => { ev.allTilesLoaded++; });
  t.viewer.scene.primitives.add(tileset);
  t.tileset = tileset;
  t.events = ev;
  return true;
};

t.remove = () => {
  t.viewer.scene.primitives.remove(t.tileset);
  t.tileset = null;
};

// Everything loaded at the current view: Cesium's own flag, after at least one allTilesLoaded
// and a frame drawn since the view was set.
t.settled = () => !!t.tileset && t.tileset.tilesLoaded && t.events.allTilesLoaded > 0 && t.frames > t.viewFrame;

// The bounding sphere's centre as Cesium's cartographic (degrees, metres above the ellipsoid).
t.sphereCentre = () => {
  const c = Cesium.Cartographic.fromCartesian(t.tileset.boundingSphere.center);
  return { lon: Cesium.Math.toDegrees(c.longitude), lat: Cesium.Math.toDegrees(c.latitude), h: c.height, radius: t.tileset.boundingSphere.radius };
};

// Looks straight down (north up) from `h` metres above the ellipsoid at lon, lat (degrees).
t.lookDown = (lon, lat, h) => {
  t.viewer.camera.setView({
    destination: Cesium.Cartesian3.fromDegrees(lon, lat, h),
    orientation: { heading: 0, pitch: -Cesium.Math.PI_OVER_TWO, roll: 0 },
  });
  t.viewFrame = t.frames;
  t.viewer.scene.requestRender();
};

const PROPS = ['building_id', 'height_m', 'source_height_m', 'parent_id', 'tile'];
function row(feature) {
  const r = {};
  for (const p of PROPS) if (feature.hasProperty(p)) r[p] = feature.getProperty(p);
  return r;
}

// Every feature of every loaded content, through content.getFeature(i).
t.features = () => {
  const out = [];
  const visit = (tile) => {
    const c = tile.content;
    if (c && c.featuresLength > 0) {
      for (let i = 0; i < c.featuresLength; i++) out.push({ content: c.url, ...row(c.getFeature(i)) });
    }
    for (const child of tile.children) visit(child);
  };
  visit(t.tileset.root);
  return out;
};

// The point ENU (e, n, u) metres about origin {lat, lon, h} (degrees, metres), placed by
// Cesium's own east-north-up frame, and its canvas pixel.
function enuFrame(origin) {
  return Cesium.Transforms.eastNorthUpToFixedFrame(Cesium.Cartesian3.fromDegrees(origin.lon, origin.lat, origin.h));
}
t.project = (origin, enu) => {
  const world = Cesium.Matrix4.multiplyByPoint(enuFrame(origin), new Cesium.Cartesian3(...enu), new Cesium.Cartesian3());
  const px = Cesium.SceneTransforms.worldToWindowCoordinates(t.viewer.scene, world);
  return px ? { x: px.x, y: px.y } : null;
};

// scene.pick at that pixel: the picked feature's properties, with the depth-buffer position
// Cesium reports there, in the same ENU.
t.pickEnu = (origin, enu) => {
  const scene = t.viewer.scene;
  const frame = enuFrame(origin);
  const px = t.project(origin, enu);
  if (!px) return { px: null };
  const picked = scene.pick(new Cesium.Cartesian2(px.x, px.y));
  const res = { px, feature: picked instanceof Cesium.Cesium3DTileFeature ? row(picked) : null };
  if (scene.pickPositionSupported) {
    const p = scene.pickPosition(new Cesium.Cartesian2(px.x, px.y));
    if (p) {
      const inv = Cesium.Matrix4.inverseTransformation(frame, new Cesium.Matrix4());
      const q = Cesium.Matrix4.multiplyByPoint(inv, p, new Cesium.Cartesian3());
      res.position = [q.x, q.y, q.z];
    }
  }
  return res;
};

// The frame Cesium drew, RGBA rows from the top, as pixels.mjs expects.
t.readPixels = () => {
  t.viewer.scene.render();
  const src = t.viewer.scene.canvas;
  const c = document.createElement('canvas');
  c.width = src.width; c.height = src.height;
  const g = c.getContext('2d');
  g.drawImage(src, 0, 0);
  const d = g.getImageData(0, 0, c.width, c.height).data;
  let s = '';
  for (let i = 0; i < d.length; i += 0x8000) s += String.fromCharCode.apply(null, d.subarray(i, i + 0x8000));
  return { width: c.width, height: c.height, base64: btoa(s) };
};

// A click on a building shows its id and height (a person's use, and the test's real click).
if (t.state === 'ready') {
  const info = document.getElementById('info');
  new Cesium.ScreenSpaceEventHandler(t.viewer.scene.canvas).setInputAction((click) => {
    const f = t.viewer.scene.pick(click.position);
    t.picked = f instanceof Cesium.Cesium3DTileFeature ? row(f) : null;
    info.textContent = t.picked ? `${t.picked.building_id}: ${t.picked.height_m.toFixed(2)} m high` : '';
  }, Cesium.ScreenSpaceEventType.LEFT_CLICK);

  // ?tileset=URL (cesium/serve.mjs prints such a URL): load it and fly to it.
  const url = new URLSearchParams(location.search).get('tileset');
  if (url) {
    t.load(url).then(() => t.viewer.zoomTo(t.tileset)).then(() => { t.shown = true; })
      .catch((e) => { t.state = 'error'; t.error = String(e && e.stack || e); });
  }
}
