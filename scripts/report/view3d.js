// The report's 3D view: organ surfaces, the mesh's organ boundaries deformed at a chosen time and
// coloured by displacement, markers (simulated and measured), the needle and the tip tracks.
// three.js (Debian's libjs-three, classic build) and its OrbitControls do the drawing and the
// mouse; window.PROSTASIM_SCENE (scene.js, from report_assets.py) holds the data.
// Sets window.prostasimView.rendered once a frame is drawn (the browser test waits for it).
(function () {
  'use strict';
  const view = (window.prostasimView = { rendered: false, error: null });
  const host = document.getElementById('view3d');
  const data = window.PROSTASIM_SCENE;
  if (!host) return;
  if (!data || typeof THREE === 'undefined') {
    host.textContent = 'The 3D view needs report_files/scene.js and three.min.js beside this page.';
    view.error = 'missing scene or three.js';
    return;
  }

  function floats(b64) {
    if (!b64) return null;
    const text = atob(b64);
    const bytes = new Uint8Array(text.length);
    for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    return new Float32Array(bytes.buffer);
  }
  function uints(b64) {
    const text = atob(b64);
    const bytes = new Uint8Array(text.length);
    for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    return new Uint32Array(bytes.buffer);
  }
  // Viridis at nine stops: perceptually even, readable for colour-blind readers.
  const VIRIDIS = [[0.267, 0.005, 0.329], [0.283, 0.141, 0.458], [0.254, 0.265, 0.530],
    [0.207, 0.372, 0.553], [0.164, 0.471, 0.558], [0.128, 0.567, 0.551], [0.135, 0.659, 0.518],
    [0.267, 0.749, 0.441], [0.478, 0.821, 0.318], [0.741, 0.873, 0.150], [0.993, 0.906, 0.144]];
  function viridis(t) {
    const x = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1);
    const i = Math.min(VIRIDIS.length - 2, Math.floor(x));
    const f = x - i;
    return VIRIDIS[i].map((c, k) => c + f * (VIRIDIS[i + 1][k] - c));
  }

  // Controls above the canvas.
  const controls = document.createElement('div');
  controls.className = 'controls';
  host.appendChild(controls);
  function labelled(text, element) {
    const label = document.createElement('label');
    label.append(text + ' ', element);
    controls.appendChild(label);
    return element;
  }
  const experimentSelect = labelled('experiment', document.createElement('select'));
  data.experiments.forEach((e, i) => experimentSelect.add(new Option(e.name, String(i))));
  const slider = labelled('time', document.createElement('input'));
  slider.type = 'range';
  slider.min = '0';
  slider.step = '1';
  const timeText = document.createElement('span');
  controls.appendChild(timeText);
  const scaleSelect = labelled('displacement ×', document.createElement('select'));
  [1, 2, 5, 10].forEach((s) => scaleSelect.add(new Option(String(s), String(s))));
  const toggles = {};
  for (const [key, text, on] of [['organs', 'organ surfaces', true], ['mesh', 'deformed mesh', true],
    ['markers', 'markers', true], ['needle', 'needle', true]]) {
    const box = document.createElement('input');
    box.type = 'checkbox';
    box.checked = on;
    toggles[key] = labelled(text, box);
  }

  const canvas = document.createElement('canvas');
  host.appendChild(canvas);
  const legend = document.createElement('div');
  legend.className = 'legend';
  host.appendChild(legend);

  const renderer = new THREE.WebGLRenderer({ canvas: canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xffffff);
  const camera = new THREE.PerspectiveCamera(35, 2, 0.5, 5000);
  camera.up.set(0, 0, 1);  // RAS: superior is up
  scene.add(new THREE.AmbientLight(0xffffff, 0.55));
  const light = new THREE.DirectionalLight(0xffffff, 0.6);
  camera.add(light);
  scene.add(camera);

  const groups = { organs: new THREE.Group(), mesh: new THREE.Group(), markers: new THREE.Group(), needle: new THREE.Group() };
  Object.values(groups).forEach((g) => scene.add(g));
  const bounds = new THREE.Box3();

  // Organ surfaces of the surface stage: translucent, in organ colours.
  for (const organ of data.organs) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(floats(organ.positions), 3));
    geometry.setIndex(new THREE.BufferAttribute(uints(organ.indices), 1));
    geometry.computeVertexNormals();
    const mesh = new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({
      color: new THREE.Color(organ.colour), transparent: true, opacity: 0.22, depthWrite: false,
      side: THREE.DoubleSide,
      // Pushed back in depth: where it coincides with the undeformed mesh, the mesh wins.
      polygonOffset: true, polygonOffsetFactor: 2, polygonOffsetUnits: 2 }));
    mesh.visible = organ.visible;
    mesh.name = organ.name;
    groups.organs.add(mesh);
    if (organ.visible) { geometry.computeBoundingBox(); bounds.union(geometry.boundingBox); }
  }

  let current = null;  // the experiment shown: its meshes, reference positions, marker objects
  const markerGeometry = new THREE.SphereGeometry(1.1, 16, 12);
  // Markers drawn over everything: they sit inside the prostate.
  // (Transparent so they are drawn after the see-through organs; the measured one smaller, so a
  // simulated marker within a millimetre of its measurement shows as a blue ring round a red dot.)
  const simulatedMaterial = new THREE.MeshBasicMaterial({ color: 0x1f77b4, depthTest: false, transparent: true });
  const measuredMaterial = new THREE.MeshBasicMaterial({ color: 0xd62728, depthTest: false, transparent: true });
  const tipMaterial = new THREE.MeshLambertMaterial({ color: 0x222222 });

  function clear(group) {
    while (group.children.length) {
      const child = group.children.pop();
      if (child.geometry && child.geometry !== markerGeometry) child.geometry.dispose();
    }
  }

  function line(points, colour, dashed) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(points, 3));
    const material = dashed ? new THREE.LineDashedMaterial({ color: colour, dashSize: 1.5, gapSize: 1 })
      : new THREE.LineBasicMaterial({ color: colour });
    const object = new THREE.Line(geometry, material);
    if (dashed) object.computeLineDistances();
    return object;
  }

  function showExperiment(index) {
    clear(groups.mesh);
    const e = data.experiments[index];
    current = { experiment: e, surfaces: [], reference: [] };
    e.surfaces.forEach((s) => {
      const reference = floats(s.positions);
      const geometry = new THREE.BufferGeometry();
      geometry.setAttribute('position', new THREE.BufferAttribute(reference.slice(), 3));
      geometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(reference.length), 3));
      geometry.setIndex(new THREE.BufferAttribute(uints(s.indices), 1));
      // The prostate opaque, the organs around it see-through, so the markers inside it and the
      // prostate behind the rectal wall and the bladder stay visible.
      const opaque = s.name === 'prostate';
      const mesh = new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({
        vertexColors: THREE.VertexColors, side: THREE.DoubleSide, transparent: !opaque,
        opacity: opaque ? 1 : 0.45, depthWrite: opaque }));
      mesh.renderOrder = opaque ? 0 : 1;
      mesh.name = s.name;
      groups.mesh.add(mesh);
      geometry.computeBoundingBox();
      bounds.union(geometry.boundingBox);
      current.surfaces.push(geometry);
      current.reference.push(reference);
    });
    current.displacements = e.displacements.map((frame) => frame.map(floats));
    slider.max = String(Math.max(0, e.times_s.length - 1));
    slider.value = slider.max;
    slider.disabled = e.times_s.length < 2;
    showFrame(Number(slider.value));
  }

  function showFrame(frame) {
    const e = current.experiment;
    const scale = Number(scaleSelect.value);
    const maxDisplacement = e.max_displacement_mm > 0 ? e.max_displacement_mm : 1;
    timeText.textContent = e.times_s.length ? `t = ${e.times_s[frame].toFixed(1)} s` : 'no time steps';
    current.surfaces.forEach((geometry, k) => {
      const reference = current.reference[k];
      const displacement = current.displacements[frame] ? current.displacements[frame][k] : null;
      const position = geometry.attributes.position.array;
      const colour = geometry.attributes.color.array;
      for (let i = 0; i < reference.length; i += 3) {
        let m = 0;
        for (let a = 0; a < 3; a++) {
          const d = displacement ? displacement[i + a] : 0;
          position[i + a] = reference[i + a] + scale * d;
          m += d * d;
        }
        const c = viridis(Math.sqrt(m) / maxDisplacement);
        colour[i] = c[0]; colour[i + 1] = c[1]; colour[i + 2] = c[2];
      }
      geometry.attributes.position.needsUpdate = true;
      geometry.attributes.color.needsUpdate = true;
      geometry.computeVertexNormals();
    });
    clear(groups.markers);
    const markers = e.markers[frame] || {};
    const simulated = markers.simulated || {};
    const measured = markers.measured || {};
    for (const id of new Set([...Object.keys(simulated), ...Object.keys(measured)])) {
      if (simulated[id]) {
        const s = new THREE.Mesh(markerGeometry, simulatedMaterial);
        s.renderOrder = 3;
        s.position.fromArray(simulated[id]);
        groups.markers.add(s);
      }
      if (measured[id]) {
        const m = new THREE.Mesh(markerGeometry, measuredMaterial);
        m.renderOrder = 4;
        m.scale.setScalar(0.6);
        m.position.fromArray(measured[id]);
        groups.markers.add(m);
      }
      if (simulated[id] && measured[id])
        groups.markers.add(line(new Float32Array([...simulated[id], ...measured[id]]), 0x333333, false));
    }
    clear(groups.needle);
    if (e.tip_simulated) groups.needle.add(line(floats(e.tip_simulated), 0x1f77b4, false));
    if (e.tip_measured) groups.needle.add(line(floats(e.tip_measured), 0xd62728, true));
    const shape = e.needle[frame] ? floats(e.needle[frame]) : null;
    if (shape && shape.length >= 6) {
      const points = [];
      for (let i = 0; i < shape.length; i += 3) points.push(new THREE.Vector3(shape[i], shape[i + 1], shape[i + 2]));
      const tube = new THREE.Mesh(new THREE.TubeGeometry(new THREE.CatmullRomCurve3(points), 4 * points.length, 0.5, 8, false),
        new THREE.MeshLambertMaterial({ color: 0x303030 }));
      groups.needle.add(tube);
      const tip = new THREE.Mesh(markerGeometry, tipMaterial);
      tip.position.copy(points[points.length - 1]);
      tip.scale.setScalar(0.8);
      groups.needle.add(tip);
    }
    legend.innerHTML = '';
    const bar = document.createElement('canvas');
    bar.width = 160; bar.height = 10;
    const context = bar.getContext('2d');
    for (let x = 0; x < 160; x++) {
      const c = viridis(x / 159);
      context.fillStyle = `rgb(${c.map((v) => Math.round(255 * v)).join(',')})`;
      context.fillRect(x, 0, 1, 10);
    }
    const caption = document.createElement('div');
    caption.innerHTML = `|displacement| 0 to ${maxDisplacement.toFixed(2)} mm` +
      '<br><span style="color:#1f77b4">●</span> simulated <span style="color:#d62728">●</span> measured' +
      (e.tip_simulated ? ' · tip track: simulated line, measured dashed' : '');
    legend.append(bar, caption);
    render();
  }

  function resize() {
    const width = canvas.clientWidth || 800;
    const height = canvas.clientHeight || 500;
    renderer.setSize(width, height, false);
    camera.aspect = width / height;
    camera.updateProjectionMatrix();
  }

  function render() {
    for (const key of Object.keys(groups)) groups[key].visible = toggles[key].checked;
    renderer.render(scene, camera);
    view.rendered = true;
  }

  const orbit = new THREE.OrbitControls(camera, canvas);
  orbit.addEventListener('change', render);
  experimentSelect.addEventListener('change', () => showExperiment(Number(experimentSelect.value)));
  slider.addEventListener('input', () => showFrame(Number(slider.value)));
  scaleSelect.addEventListener('change', () => showFrame(Number(slider.value)));
  Object.values(toggles).forEach((box) => box.addEventListener('change', render));
  window.addEventListener('resize', () => { resize(); render(); });

  try {
    resize();
    if (data.experiments.length) showExperiment(0);
    if (bounds.isEmpty()) bounds.set(new THREE.Vector3(-50, -50, -50), new THREE.Vector3(50, 50, 50));
    // Aim at the prostate (the organ the markers are in) when the mesh has one.
    const prostate = groups.mesh.children.find((m) => m.name === 'prostate');
    const centre = prostate ? new THREE.Box3().setFromObject(prostate).getCenter(new THREE.Vector3())
      : bounds.getCenter(new THREE.Vector3());
    const radius = bounds.getSize(new THREE.Vector3()).length() / 2;
    // From the patient's right, anterior and a little above: prostate, rectum and guide all in view.
    camera.position.copy(centre).add(new THREE.Vector3(-1.1, 1.5, 0.7).normalize().multiplyScalar(radius * 2.7));
    orbit.target.copy(centre);
    orbit.update();
    render();
  } catch (error) {
    view.error = String(error);
    throw error;
  }
})();
