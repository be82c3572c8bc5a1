// flightdeck-cosim: the 3D view's load on a page without a GPU (started with web/plots.js).
//
// viser 1.1.1 renders its 3D canvas on demand (three.js through react-three-fiber): every
// message batch that touches the scene asks for a render and opens a 250 ms window of
// continuous frames, and a batch that touches the scene is applied only in the next 3D frame,
// so a panel or plot update queued behind it waits for the 3D view to render. With WebGL in
// software (SwiftShader, llvmpipe: no GPU) a 3D frame costs far more than the rest of the page
// together, and the page painted about a frame a second at x10 (docs/web.md).
//
// When the page's WebGL is software (or ?light3d is in the URL, and not ?full3d), this makes
// the 3D view "light": three.js renders it at most RATE_HZ times a second (the frames between
// run the scene's updates and apply the queued messages, but draw nothing: the canvas keeps
// its picture), at half the pixel ratio (viser's own fixedDpr setting). The page says so in a
// note over the 3D view. window.fdView3d holds the mode and its counts (the bench reports
// them: `requests` the renders asked for, `renders` those done).
(function () {
  if (window.fdView3d) return;
  const q = new URLSearchParams(location.search);
  const RATE_HZ = +(q.get("rate3d") || 4);
  const DPR = +(q.get("dpr3d") || 0.5);
  const SHARE = +(q.get("share3d") || 0.25); // of the main thread's time, at most
  const LABEL = "3D light (reported by the page)"; // web/tabs.py LIGHT_BUTTON
  const SKY = [[110, 160, 220], [228, 238, 248]]; // the sky's top and bottom (web/app.py SKY_RGB)
  const st = { mode: "pending", renderer: "", software: null, rate_Hz: null, dpr: null,
    share: null, gap_ms: null, cost_ms: null, requests: 0, renders: 0, why: "", told: null };
  window.fdView3d = st;

  function viewerOf(el) {
    // viser's ViewerContext value, from the React fiber of an element inside its provider
    // (our HTML is set as innerHTML: the nearest element React made is an ancestor)
    let key;
    while (el && !(key = Object.keys(el).find((k) => k.startsWith("__reactFiber$")))) el = el.parentElement;
    for (let f = el ? el[key] : null; f; f = f.return) {
      const v = f.memoizedProps && f.memoizedProps.value;
      if (v && v.mutable && v.mutable.current && "requestRender" in v.mutable.current && v.useDevSettings) return v;
    }
    return null;
  }

  function rendererName(gl) {
    try {
      const ext = gl.getExtension("WEBGL_debug_renderer_info");
      return String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
    } catch (e) {
      return "";
    }
  }

  function note(text) {
    let n = document.getElementById("fd-3d-note");
    if (!n) {
      n = document.createElement("div");
      n.id = "fd-3d-note";
      n.style.cssText = "position:fixed;left:50%;transform:translateX(-50%);bottom:8px;z-index:1000;" +
        "max-width:400px;" +
        "padding:4px 8px;border-radius:4px;background:rgba(255,250,220,0.92);color:#333;" +
        "font:12px sans-serif;box-shadow:0 1px 3px rgba(0,0,0,0.3);pointer-events:none";
      document.body.appendChild(n);
    }
    n.textContent = text;
  }

  function light(viewer, three) {
    // every 3D render goes through the renderer's render(): viser's requests and their settle
    // window, the camera controls' own frames, the heartbeat. A render within `gap` of the
    // last one is skipped (the canvas keeps its picture: preserveDrawingBuffer), and the
    // newest state is rendered once the gap is over. The gap is the cap's period, or longer
    // when a 3D frame costs more than SHARE of the main thread: a frame that renders costs its
    // draw calls and, with software compositing, a read-back of the canvas in the next commit
    // that waits for the software GPU (seen: ~200 ms a render on the loaded machine, the page
    // then painted a frame a second); so its excess over a plain frame is measured, and the
    // 3D view renders at most once in cost / SHARE, leaving the rest to the panels and plots.
    const gl = three.gl;
    const render = gl.render.bind(gl);
    const period = 1000 / RATE_HZ;
    let last = -Infinity;
    let pending = false;
    let renderFrame = null; // the animation frame (its timestamp) of the last render
    let prevT = null;
    let plain = 1000 / 60; // a frame without a 3D render (smoothed), ms
    const none = q.has("no3d"); // the ablation: messages applied, nothing drawn
    gl.render = (scene, camera) => {
      st.requests++;
      if (none) return;
      const now = performance.now();
      if (now - last < st.gap_ms) {
        pending = true;
        return;
      }
      last = now;
      pending = false;
      st.renders++;
      renderFrame = document.timeline.currentTime;
      render(scene, camera);
    };
    st.gap_ms = period;
    st.cost_ms = 0;
    (function tick(t) {
      if (renderFrame !== null && t > renderFrame) {
        const cost = Math.max(t - renderFrame - plain, 0);
        st.cost_ms = st.renders > 1 ? 0.7 * st.cost_ms + 0.3 * cost : cost;
        st.gap_ms = Math.max(period, st.cost_ms / SHARE);
        renderFrame = null;
      } else if (prevT !== null && renderFrame === null) {
        plain = 0.9 * plain + 0.1 * Math.min(t - prevT, 1000);
      }
      prevT = t;
      if (pending && performance.now() - last >= st.gap_ms) three.invalidate();
      requestAnimationFrame(tick);
    })(document.timeline.currentTime);
    viewer.useDevSettings.set({ fixedDpr: DPR });
    sky(viewer, three);
    st.mode = "light";
    st.rate_Hz = RATE_HZ;
    st.share = SHARE;
    st.dpr = DPR;
    tell();
    note(`3D view reduced${st.software ? " (software WebGL, no GPU)" : ""}: at most ${RATE_HZ} ` +
      `frames a second (fewer when the page is busy), ${DPR}x resolution; the panels and ` +
      "plots are not. ?full3d for full.");
  }

  function tell() {
    // the server sends the scene at the rate a light tab draws it once every tab has said so
    // (web/tabs.py LIGHT_BUTTON: a button in the folded "Plot samples" folder). It may mount
    // after the 3D view, and a reconnected tab (a new client id) has a new one: each button
    // element is clicked once, looked for every second (st.told: when the last was clicked)
    let clicked = null;
    (function look() {
      const b = [...document.querySelectorAll("button")].find((e) => e.textContent.trim() === LABEL);
      if (b && b !== clicked) {
        b.click();
        clicked = b;
        st.told = performance.now();
      }
      setTimeout(look, 1000);
    })();
  }

  function sky(viewer, three) {
    // viser draws its background image as a full-screen quad whose shader writes gl_FragDepth
    // (for images with depth), drawn in every render even with no image (it then discards
    // every fragment). In software WebGL that quad was half of a 3D frame's CPU (measured: ~15
    // of ~30 ms at 0.5x, docs/web.md), so in the light mode it is hidden and the app's sky (a
    // vertical gradient, web/app.py SKY_RGB) is the canvas's CSS background: the canvas is
    // transparent where nothing is drawn (three.js clears to alpha 0), so the picture is the same.
    const bg = viewer.mutable.current.backgroundMaterial;
    let hidden = 0;
    three.scene.traverse((o) => {
      if (bg && o.isMesh && o.material === bg) {
        o.visible = false;
        hidden++;
      }
    });
    const c = three.gl.domElement;
    const [top, bottom] = SKY;
    c.style.background = `linear-gradient(rgb(${top}), rgb(${bottom}))`;
    st.sky_quad_hidden = hidden;
  }

  function setup() {
    const canvas = [...document.querySelectorAll("canvas")].find((c) => !c.closest(".fd-plot"));
    const anchor = document.querySelector(".fd-plot");
    const viewer = anchor && viewerOf(anchor);
    const scene = viewer && viewer.mutable.current.scene;
    const root = scene && scene.__r3f && scene.__r3f.root;
    if (!canvas || !viewer || !root || !root.getState) return false;
    const three = root.getState();
    st.renderer = rendererName(three.gl.getContext());
    st.software = /swiftshader|llvmpipe|softpipe|software/i.test(st.renderer);
    const want = q.has("full3d") ? false : q.has("light3d") || q.has("no3d") || st.software;
    if (want) light(viewer, three);
    else st.mode = "full";
    return true;
  }

  let tries = 0;
  (function attempt() {
    if (setup()) return;
    if (++tries > 120) {
      st.mode = "full";
      st.why = "viser's 3D view not found (another viser version?): left as it is";
      return;
    }
    setTimeout(attempt, 500);
  })();
})();
