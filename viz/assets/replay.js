// The replay page of one hpr run. Everything it shows comes from the JSON in #run-data (see
// viz/src/replay/page.rs for its layout); the page needs no network and nothing installed.
(function () {
  'use strict';

  var SVGNS = 'http://www.w3.org/2000/svg';
  var D = JSON.parse(document.getElementById('run-data').textContent);
  var S = D.scenario, R = D.run, L = D.layout, ST = D.style;
  var T = D.steps.length;
  var N_ROBOTS = S.robots.length;
  var HAS_MAPS = D.maps.length === N_ROBOTS && N_ROBOTS > 0;

  var state = { t: 0, robot: -1, hoverEdge: -1, pinnedEdge: -1, playing: false, speed: 1 };

  // ---------------------------------------------------------------- helpers

  function svgEl(name, attrs, parent) {
    var e = document.createElementNS(SVGNS, name);
    if (attrs) {
      for (var k in attrs) {
        if (Object.prototype.hasOwnProperty.call(attrs, k)) e.setAttribute(k, attrs[k]);
      }
    }
    if (parent) parent.appendChild(e);
    return e;
  }

  function htmlEl(tag, attrs, text, parent) {
    var e = document.createElement(tag);
    if (attrs) {
      for (var k in attrs) {
        if (Object.prototype.hasOwnProperty.call(attrs, k)) e.setAttribute(k, attrs[k]);
      }
    }
    if (text !== undefined && text !== null) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }

  function clear(e) {
    while (e.firstChild) e.removeChild(e.firstChild);
  }

  function fmt(x) {
    return (Math.round(x * 1000) / 1000).toFixed(3);
  }

  function r1(x) {
    return Math.round(x * 10) / 10;
  }

  function robotType(r) { return S.robots[r][0]; }
  function robotGoal(r) { return S.robots[r][2]; }
  function robotColour(r) { return S.types[robotType(r)].colour; }
  function typeName(t) { return S.types[t].name; }

  function supportText(s) {
    return 'robot ' + s[1] + ' supports robot ' + s[0] + ' on edge (' + s[2] + ',' + s[3] + ') from node ' + s[4];
  }

  function endReasonText(reason) {
    var words = {
      all_home: 'all robots home', step_limit: 'step limit reached', stalled: 'stalled (no robot could move)',
      all_failed: 'every robot still out failed', interrupted: 'interrupted'
    };
    return words[reason] || String(reason);
  }

  // Node of every robot at step t (before the step's moves; t = T: the final nodes).
  function positionsAt(t) {
    if (t < T) return D.steps[t].pos;
    if (T > 0) return D.steps[T - 1].next;
    return S.robots.map(function (r) { return r[1]; });
  }

  // Where robots are drawn: on their node, or around it when they share it.
  function robotPoints(pos) {
    return pos.map(function (node, r) {
      var p = L.nodes[node] || [0, 0];
      var sharing = [];
      for (var i = 0; i < pos.length; i++) if (pos[i] === node) sharing.push(i);
      if (sharing.length < 2) return [p[0], p[1]];
      var k = sharing.indexOf(r);
      var angle = -Math.PI / 2 + 2 * Math.PI * k / sharing.length;
      return [r1(p[0] + ST.share_offset * Math.cos(angle)), r1(p[1] + ST.share_offset * Math.sin(angle))];
    });
  }

  function convexHull(points) {
    var pts = points.slice().sort(function (a, b) { return a[0] - b[0] || a[1] - b[1]; });
    var uniq = [];
    pts.forEach(function (p) {
      var q = uniq[uniq.length - 1];
      if (!q || q[0] !== p[0] || q[1] !== p[1]) uniq.push(p);
    });
    if (uniq.length < 3) return uniq;
    function cross(o, a, b) { return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]); }
    var hull = [];
    [uniq, uniq.slice().reverse()].forEach(function (list) {
      var start = hull.length;
      list.forEach(function (p) {
        while (hull.length >= start + 2 && cross(hull[hull.length - 2], hull[hull.length - 1], p) <= 0) hull.pop();
        hull.push(p);
      });
      hull.pop();
    });
    return hull;
  }

  // Team cost before step t, and per robot.
  var costBefore = [0];
  var robotCostBefore = [S.robots.map(function () { return 0; })];
  D.steps.forEach(function (step, t) {
    costBefore.push(step.cost_so_far);
    robotCostBefore.push(robotCostBefore[t].map(function (c, r) { return c + (step.costs[r] || 0); }));
  });

  // ---------------------------------------------------------------- the static drawing

  var svg = document.getElementById('graph');
  svg.setAttribute('viewBox', '0 0 ' + L.width + ' ' + L.height);
  var layerNames = ['background', 'ranges', 'hulls', 'supportUnder', 'edges', 'links', 'supportLines',
    'supportNodes', 'nodes', 'supportRings', 'labels', 'goals', 'hits', 'moves', 'robots'];
  var layer = {};
  layerNames.forEach(function (name) { layer[name] = svgEl('g', { 'class': 'layer-' + name }, svg); });

  var background = svgEl('rect', { x: 0, y: 0, width: L.width, height: L.height, fill: 'transparent' },
    layer.background);
  background.addEventListener('click', function () {
    state.pinnedEdge = -1;
    updateEdgeHighlight();
  });

  var edgeEls = S.edges.map(function (edge, i) {
    var a = L.nodes[edge[0]], b = L.nodes[edge[1]];
    var line = svgEl('line', {
      x1: a[0], y1: a[1], x2: b[0], y2: b[1], 'class': edge[2].length ? 'edge risky' : 'edge'
    }, layer.edges);
    var hit = svgEl('line', { x1: a[0], y1: a[1], x2: b[0], y2: b[1], 'class': 'edge-hit' }, layer.hits);
    svgEl('title', null, hit).textContent = edgeTitle(i);
    hit.addEventListener('mouseenter', function () { state.hoverEdge = i; updateEdgeHighlight(); });
    hit.addEventListener('mouseleave', function () { state.hoverEdge = -1; updateEdgeHighlight(); });
    hit.addEventListener('click', function (ev) {
      ev.stopPropagation();
      state.pinnedEdge = state.pinnedEdge === i ? -1 : i;
      updateEdgeHighlight();
    });
    return line;
  });

  function edgeTitle(i) {
    var e = S.edges[i];
    var text = 'edge (' + e[0] + ',' + e[1] + ')';
    if (e[2].length) text += ', risky; support node' + (e[2].length > 1 ? 's ' : ' ') + e[2].join(', ');
    return text;
  }

  var supportNodeEls = {};
  S.edges.forEach(function (edge) {
    edge[2].forEach(function (n) {
      if (supportNodeEls[n]) return;
      var p = L.nodes[n], d = 9;
      supportNodeEls[n] = svgEl('path', {
        d: 'M' + p[0] + ',' + (p[1] - d) + ' L' + (p[0] + d) + ',' + p[1] + ' L' + p[0] + ',' + (p[1] + d) +
          ' L' + (p[0] - d) + ',' + p[1] + ' Z',
        'class': 'support-node'
      }, layer.supportNodes);
    });
  });

  var nodeEls = L.nodes.map(function (p, n) {
    var c = svgEl('circle', { cx: p[0], cy: p[1], r: 4.5, 'class': 'node' }, layer.nodes);
    var xy = S.coordinates[n];
    svgEl('title', null, c).textContent = 'node ' + n + ' (' + xy[0] + ', ' + xy[1] + ')';
    return c;
  });
  var labelEls = L.nodes.map(function (p, n) {
    var t = svgEl('text', { x: r1(p[0] + 6), y: r1(p[1] + 14), 'class': 'node-label' }, layer.labels);
    t.textContent = String(n);
    return t;
  });

  S.robots.forEach(function (robot, r) {
    var p = L.nodes[robot[2]], colour = robotColour(r);
    var g = svgEl('g', { 'class': 'goal' }, layer.goals);
    svgEl('line', { x1: p[0], y1: p[1], x2: p[0], y2: p[1] - 22, 'class': 'goal-pole' }, g);
    svgEl('path', {
      d: 'M' + p[0] + ',' + (p[1] - 22) + ' L' + (p[0] + 13) + ',' + (p[1] - 18) + ' L' + p[0] + ',' + (p[1] - 14) + ' Z',
      fill: colour, stroke: colour
    }, g);
    var label = svgEl('text', { x: p[0] + 14, y: p[1] - 21, fill: colour, 'class': 'goal-label' }, g);
    label.textContent = String(r);
    svgEl('title', null, g).textContent = 'goal of robot ' + r + ' (node ' + robot[2] + ')';
  });

  var robotEls = S.robots.map(function (robot, r) {
    var g = svgEl('g', { 'class': 'robot' }, layer.robots);
    svgEl('circle', { cx: 0, cy: 0, r: ST.robot_radius, fill: robotColour(r) }, g);
    var label = svgEl('text', { x: 0, y: 4 }, g);
    label.textContent = String(r);
    var title = svgEl('title', null, g);
    g.addEventListener('click', function (ev) {
      ev.stopPropagation();
      selectRobot(state.robot === r ? -1 : r);
    });
    return { g: g, title: title };
  });

  var sensingCircle = svgEl('circle', { 'class': 'range sensing', r: 0, cx: 0, cy: 0 }, layer.ranges);
  var commCircle = svgEl('circle', { 'class': 'range comm', r: 0, cx: 0, cy: 0 }, layer.ranges);

  // ---------------------------------------------------------------- what changes with the step

  function ease(x) { return x < 0.5 ? 2 * x * x : 1 - Math.pow(-2 * x + 2, 2) / 2; }

  // Robots and everything attached to them at step t, `frac` of the way to the next nodes.
  function drawDynamic(t, frac) {
    var step = t < T ? D.steps[t] : null;
    var pts = robotPoints(positionsAt(t));
    var nextPts = step ? robotPoints(step.next) : pts;
    if (frac > 0 && step) {
      var f = ease(Math.min(1, frac));
      pts = pts.map(function (p, r) {
        return [p[0] + (nextPts[r][0] - p[0]) * f, p[1] + (nextPts[r][1] - p[1]) * f];
      });
    }
    pts.forEach(function (p, r) {
      robotEls[r].g.setAttribute('transform', 'translate(' + r1(p[0]) + ',' + r1(p[1]) + ')');
    });

    clear(layer.hulls);
    clear(layer.links);
    clear(layer.supportUnder);
    clear(layer.supportLines);
    clear(layer.supportRings);
    clear(layer.moves);
    if (step) {
      step.groups.forEach(function (group) {
        if (group.length < 2) return;
        var hull = convexHull(group.map(function (r) { return pts[r]; }));
        if (!hull.length) return;
        var d = hull.map(function (p, i) { return (i ? 'L' : 'M') + r1(p[0]) + ',' + r1(p[1]); }).join(' ') + ' Z';
        svgEl('path', {
          d: d, 'class': 'hull', fill: ST.group, stroke: ST.group, 'stroke-width': 2 * ST.robot_radius + 14
        }, layer.hulls);
      });
      step.links.forEach(function (link) {
        var a = pts[link[0]], b = pts[link[1]];
        svgEl('line', { x1: a[0], y1: a[1], x2: b[0], y2: b[1], 'class': 'link', stroke: ST.link }, layer.links);
      });
      step.supports.forEach(function (s) {
        var a = L.nodes[s[2]], b = L.nodes[s[3]], n = L.nodes[s[4]], p = pts[s[1]];
        svgEl('line', { x1: a[0], y1: a[1], x2: b[0], y2: b[1], 'class': 'support-under' }, layer.supportUnder);
        svgEl('line', { x1: p[0], y1: p[1], x2: n[0], y2: n[1], 'class': 'support-line' }, layer.supportLines);
        svgEl('circle', { cx: n[0], cy: n[1], r: ringRadius(positionsAt(t), s[4]), 'class': 'support-ring' },
          layer.supportRings);
      });
      if (frac <= 0) {
        step.pos.forEach(function (node, r) {
          if (node !== step.next[r]) drawArrow(pts[r], nextPts[r], robotColour(r));
        });
      }
    }
    if (state.robot >= 0) {
      var p = pts[state.robot], type = S.types[robotType(state.robot)], colour = robotColour(state.robot);
      [[sensingCircle, type.sensing], [commCircle, type.comm]].forEach(function (pair) {
        pair[0].setAttribute('cx', r1(p[0]));
        pair[0].setAttribute('cy', r1(p[1]));
        pair[0].setAttribute('r', r1(pair[1] * L.scale));
        pair[0].setAttribute('stroke', colour);
        pair[0].style.display = '';
      });
    } else {
      sensingCircle.style.display = 'none';
      commCircle.style.display = 'none';
    }
  }

  // A ring around a support node, around the robots on it when they share it.
  function ringRadius(pos, node) {
    var on = pos.filter(function (n) { return n === node; }).length;
    return on >= 2 ? ST.share_offset + ST.robot_radius + 4 : 14;
  }

  function drawArrow(from, to, colour) {
    var dx = to[0] - from[0], dy = to[1] - from[1], len = Math.sqrt(dx * dx + dy * dy);
    var rr = ST.robot_radius;
    if (len < 2 * rr + 6) return;
    var ux = dx / len, uy = dy / len;
    var s = [from[0] + ux * (rr + 2), from[1] + uy * (rr + 2)];
    var e = [to[0] - ux * 7, to[1] - uy * 7];
    var b = [e[0] - ux * 9, e[1] - uy * 9];
    var px = -uy * 4.5, py = ux * 4.5;
    var g = svgEl('g', { 'class': 'move' }, layer.moves);
    svgEl('line', { x1: r1(s[0]), y1: r1(s[1]), x2: r1(b[0]), y2: r1(b[1]), stroke: colour, 'stroke-width': 2 }, g);
    svgEl('path', {
      d: 'M' + r1(e[0]) + ',' + r1(e[1]) + ' L' + r1(b[0] + px) + ',' + r1(b[1] + py) + ' L' + r1(b[0] - px) + ',' +
        r1(b[1] - py) + ' Z',
      fill: colour
    }, g);
  }

  // The selected robot's partial map at step t: what it has learned in steps 0..=t.
  // Robot r's partial map after step t's communication; null without a robot or maps.
  function mapAt(r, t) {
    if (!HAS_MAPS || T === 0 || !(r >= 0 && r < D.maps.length)) return null;
    var upTo = Math.min(t, T - 1), m = D.maps[r];
    function known(k) { return k >= 0 && k <= upTo; }
    return {
      node: m.nodes.map(known),
      sensed: m.sensed.map(known),
      edge: m.edges.map(known)
    };
  }

  function drawMap(t) {
    var r = state.robot;
    var map = r >= 0 ? mapAt(r, t) : null;
    svg.classList.toggle('map', !!map);
    var colour = r >= 0 ? robotColour(r) : null;
    edgeEls.forEach(function (e, i) {
      e.classList.toggle('known', !!map && map.edge[i]);
      e.classList.toggle('unknown', !!map && !map.edge[i]);
    });
    nodeEls.forEach(function (c, n) {
      var sensed = !!map && map.sensed[n];
      var frontier = !!map && !sensed && map.node[n];
      var unknown = !!map && !sensed && !frontier;
      c.classList.toggle('sensed', sensed);
      c.classList.toggle('frontier', frontier);
      c.classList.toggle('unknown', unknown);
      labelEls[n].classList.toggle('unknown', unknown);
      if (supportNodeEls[n]) supportNodeEls[n].classList.toggle('unknown', unknown);
      if (sensed) {
        c.setAttribute('r', 5.5);
        c.style.fill = colour;
        c.style.fillOpacity = '0.45';
        c.style.stroke = colour;
      } else if (frontier) {
        c.setAttribute('r', 5.5);
        c.style.fill = '#fff';
        c.style.fillOpacity = '';
        c.style.stroke = colour;
      } else {
        c.setAttribute('r', 4.5);
        c.style.fill = '';
        c.style.fillOpacity = '';
        c.style.stroke = '';
      }
    });
    robotEls.forEach(function (e, i) { e.g.classList.toggle('sel', i === r); });
    return map;
  }

  function updateEdgeHighlight() {
    var shown = state.hoverEdge >= 0 ? state.hoverEdge : state.pinnedEdge;
    edgeEls.forEach(function (e, i) { e.classList.toggle('hl', i === shown); });
    var hot = {};
    if (shown >= 0) S.edges[shown][2].forEach(function (n) { hot[n] = true; });
    Object.keys(supportNodeEls).forEach(function (n) { supportNodeEls[n].classList.toggle('hl', !!hot[n]); });
    var info = document.getElementById('edge-info');
    clear(info);
    if (shown < 0) {
      info.className = 'muted';
      info.textContent = 'hover or click an edge';
      return;
    }
    info.className = '';
    var e = S.edges[shown], a = S.coordinates[e[0]], b = S.coordinates[e[1]];
    var length = Math.sqrt(Math.pow(a[0] - b[0], 2) + Math.pow(a[1] - b[1], 2));
    htmlEl('div', null, edgeTitle(shown), info);
    htmlEl('div', { 'class': 'muted' }, 'length ' + fmt(length) + (state.pinnedEdge === shown ? ' (pinned; click again to release)' : ''), info);
    if (state.robot >= 0) {
      var map = mapAt(state.robot, state.t);
      if (map) htmlEl('div', null, 'robot ' + state.robot + (map.edge[shown] ? ' knows' : ' does not know') + ' this edge', info);
    }
  }

  // ---------------------------------------------------------------- the side panel

  function buildHead() {
    var head = document.getElementById('head');
    htmlEl('h1', null, S.name, head);
    htmlEl('div', { 'class': 'muted' },
      'algo ' + R.algo + ' \u00b7 solver ' + R.solver + ' \u00b7 seed ' + R.seed + ' \u00b7 ' + S.n_nodes + ' nodes, ' +
      S.edges.length + ' edges, ' + N_ROBOTS + ' robots', head);
    var result = htmlEl('div', { 'class': 'result' }, null, head);
    htmlEl('b', null, 'Result: ', result);
    result.appendChild(document.createTextNode(
      endReasonText(R.end_reason) + ' after ' + R.steps + ' step' + (R.steps === 1 ? '' : 's') +
      ' (limit ' + R.step_limit + '); total cost ' + fmt(R.total_cost) + '; ' + R.robots_at_goal + '/' + R.n_robots +
      ' robots home; ' + R.supports + ' support' + (R.supports === 1 ? '' : 's') +
      (R.violations ? '; ' + R.violations + ' violations' : '')));
  }

  function buildSelect() {
    var select = document.getElementById('robot-select');
    htmlEl('option', { value: '-1' }, 'none', select);
    S.robots.forEach(function (robot, r) {
      htmlEl('option', { value: String(r) }, 'robot ' + r + ' (' + typeName(robot[0]) + ')', select);
    });
    select.addEventListener('change', function () { selectRobot(parseInt(select.value, 10)); });
  }

  function buildLegend() {
    var legend = document.getElementById('legend');
    function row(draw, label) {
      var div = htmlEl('div', { 'class': 'row' }, null, legend);
      var icon = svgEl('svg', { viewBox: '0 0 30 18' }, div);
      draw(icon);
      htmlEl('span', null, label, div);
    }
    S.types.forEach(function (type) {
      row(function (s) { svgEl('circle', { cx: 15, cy: 9, r: 7, fill: type.colour }, s); }, type.name);
    });
    row(function (s) {
      svgEl('line', { x1: 10, y1: 17, x2: 10, y2: 1, 'class': 'goal-pole' }, s);
      svgEl('path', { d: 'M10,1 L22,5 L10,9 Z', fill: '#555' }, s);
    }, 'goal (robot id)');
    row(function (s) { svgEl('line', { x1: 2, y1: 9, x2: 28, y2: 9, 'class': 'edge' }, s); }, 'edge');
    row(function (s) { svgEl('line', { x1: 2, y1: 9, x2: 28, y2: 9, 'class': 'edge risky' }, s); }, 'risky edge');
    row(function (s) { svgEl('path', { d: 'M15,2 L22,9 L15,16 L8,9 Z', 'class': 'support-node' }, s); }, 'support node');
    row(function (s) { svgEl('line', { x1: 2, y1: 9, x2: 28, y2: 9, 'class': 'link', stroke: ST.link }, s); }, 'radio link');
    row(function (s) {
      svgEl('rect', { x: 1, y: 3, width: 28, height: 12, rx: 6, fill: ST.group, opacity: 0.35 }, s);
    }, 'communication group');
    row(function (s) {
      svgEl('line', { x1: 3, y1: 9, x2: 27, y2: 9, 'class': 'support-under' }, s);
      svgEl('line', { x1: 3, y1: 9, x2: 27, y2: 9, 'class': 'support-line' }, s);
    }, 'support');
    row(function (s) {
      svgEl('line', { x1: 2, y1: 9, x2: 20, y2: 9, stroke: '#555', 'stroke-width': 2 }, s);
      svgEl('path', { d: 'M28,9 L19,5 L19,13 Z', fill: '#555' }, s);
    }, 'move this step');
    row(function (s) {
      svgEl('circle', { cx: 8, cy: 9, r: 5, fill: '#888', stroke: '#888', 'stroke-width': 1.8 }, s);
      svgEl('circle', { cx: 22, cy: 9, r: 5, fill: '#fff', stroke: '#888', 'stroke-width': 1.8, 'stroke-dasharray': '2 2' }, s);
    }, 'sensed / frontier');
    row(function (s) {
      svgEl('circle', { cx: 15, cy: 9, r: 8, fill: 'none', stroke: '#888', 'stroke-width': 1.5, 'stroke-dasharray': '5 4' }, s);
    }, 'sensing radius');
    row(function (s) {
      svgEl('circle', { cx: 15, cy: 9, r: 8, fill: 'none', stroke: '#888', 'stroke-width': 2, 'stroke-dasharray': '1 4', 'stroke-linecap': 'round' }, s);
    }, 'comm. range');
  }

  function kv(parent, pairs) {
    var box = htmlEl('div', { 'class': 'kv' }, null, parent);
    pairs.forEach(function (p) {
      htmlEl('span', null, p[0], box);
      htmlEl('span', { 'class': 'num' }, p[1], box);
    });
  }

  function robotStatus(r, t) {
    if (t >= T) {
      var end = R.robots[r];
      if (end.reached) return 'home' + (end.arrival_step !== null && end.arrival_step !== undefined ? ' (step ' + end.arrival_step + ')' : '');
      if (end.failed) return 'failed';
      return 'not home';
    }
    var step = D.steps[t];
    if (step.active.indexOf(r) >= 0) {
      if (step.pos[r] !== step.next[r]) return 'moves to ' + step.next[r];
      for (var i = 0; i < step.supports.length; i++) if (step.supports[i][1] === r) return 'supports ' + step.supports[i][0];
      return 'waits';
    }
    if (step.pos[r] === robotGoal(r)) return 'home';
    return R.robots[r].failed ? 'failed' : 'inactive';
  }

  function updatePanel(t, map) {
    var step = t < T ? D.steps[t] : null;
    document.getElementById('counter').textContent = 'step ' + t + ' / ' + T;
    var scrub = document.getElementById('scrubber');
    scrub.max = String(T);
    scrub.value = String(t);
    document.getElementById('play').textContent = state.playing ? '\u275A\u275A pause' : '\u25B6 play';

    var caption = document.getElementById('caption');
    caption.textContent = 'step ' + t + ' / ' + T + (step ? '' : ' (final)') + ' \u00b7 cost so far ' + fmt(costBefore[t]) +
      (state.robot >= 0 ? ' \u00b7 partial map of robot ' + state.robot : '');

    var info = document.getElementById('step-info');
    clear(info);
    if (step) {
      kv(info, [
        ['positions', 'before step ' + t + '\u2019s moves'],
        ['this step\u2019s cost', '+' + fmt(step.step_cost)],
        ['cost so far', fmt(costBefore[t]) + ' \u2192 ' + fmt(step.cost_so_far)],
        ['active robots', step.active.length + ' of ' + N_ROBOTS]
      ]);
    } else {
      var fin = htmlEl('div', { 'class': 'final' }, null, info);
      htmlEl('b', null, T === 0 ? 'No step was run. ' : 'Final positions. ', fin);
      fin.appendChild(document.createTextNode('Run ended: ' + endReasonText(R.end_reason) + ' (' + R.end_reason + '). Total cost ' +
        fmt(R.total_cost) + ', ' + R.robots_at_goal + '/' + R.n_robots + ' robots home.'));
    }

    var sup = document.getElementById('supports');
    clear(sup);
    if (step && step.supports.length) {
      step.supports.forEach(function (s) { htmlEl('div', { 'class': 'support-line' }, supportText(s), sup); });
    } else {
      htmlEl('div', { 'class': 'muted' }, step ? 'no support this step' : '\u2014', sup);
    }

    var groups = document.getElementById('groups');
    clear(groups);
    if (step) {
      var line = htmlEl('div', null, null, groups);
      htmlEl('span', { 'class': 'muted' }, 'groups: ', line);
      if (!step.groups.length) htmlEl('span', { 'class': 'muted' }, 'none', line);
      step.groups.forEach(function (g) { htmlEl('span', { 'class': 'chip' }, '{' + g.join(', ') + '}', line); });
      htmlEl('div', { 'class': 'muted' }, step.links.length + ' link' + (step.links.length === 1 ? '' : 's') +
        (step.links.length ? ': ' + step.links.map(function (l) { return l[0] + '\u2013' + l[1]; }).join(', ') : ''), groups);
    } else {
      htmlEl('div', { 'class': 'muted' }, '\u2014', groups);
    }

    var mapInfo = document.getElementById('map-info');
    clear(mapInfo);
    var select = document.getElementById('robot-select');
    select.value = String(state.robot);
    if (state.robot < 0) {
      htmlEl('div', { 'class': 'muted' }, 'choose a robot (or click one) to see what it knows', mapInfo);
    } else if (!map) {
      htmlEl('div', { 'class': 'muted' }, T === 0 ? 'no step was run: nothing learned' : 'this run did not record partial maps', mapInfo);
    } else {
      var count = function (list) { return list.filter(function (x) { return x; }).length; };
      var nSensed = count(map.sensed), nKnown = 0;
      map.node.forEach(function (k, n) { if (k || map.sensed[n]) nKnown++; });
      htmlEl('div', null, (t < T ? 'After step ' + t + '\u2019s communication' : 'At the end') + ', robot ' + state.robot +
        ' knows ' + nKnown + ' of ' + S.n_nodes + ' nodes (' + nSensed + ' sensed, ' + (nKnown - nSensed) +
        ' frontier) and ' + count(map.edge) + ' of ' + S.edges.length + ' edges.', mapInfo);
      var type = S.types[robotType(state.robot)];
      htmlEl('div', { 'class': 'muted' }, 'sensing radius ' + fmt(type.sensing) + ', communication range ' + fmt(type.comm), mapInfo);
    }

    var table = document.getElementById('robots');
    clear(table);
    var headRow = htmlEl('tr', null, null, htmlEl('thead', null, null, table));
    [['robot', ''], ['type', ''], ['node', 'r'], ['goal', 'r'], ['cost so far', 'r'], ['status', '']].forEach(function (h) {
      htmlEl('th', h[1] ? { 'class': h[1] } : null, h[0], headRow);
    });
    var body = htmlEl('tbody', null, null, table);
    var pos = positionsAt(t);
    S.robots.forEach(function (robot, r) {
      var tr = htmlEl('tr', r === state.robot ? { 'class': 'sel' } : null, null, body);
      var cell = htmlEl('td', null, null, tr);
      var dot = htmlEl('span', { 'class': 'dot' }, null, cell);
      dot.style.background = robotColour(r);
      cell.appendChild(document.createTextNode(String(r)));
      htmlEl('td', null, typeName(robot[0]), tr);
      htmlEl('td', { 'class': 'r' }, String(pos[r]), tr);
      htmlEl('td', { 'class': 'r' }, String(robot[2]), tr);
      htmlEl('td', { 'class': 'r' }, fmt(robotCostBefore[t][r]), tr);
      htmlEl('td', null, robotStatus(r, t), tr);
      tr.addEventListener('click', function () { selectRobot(state.robot === r ? -1 : r); });
      robotEls[r].title.textContent = 'robot ' + r + ' (' + typeName(robot[0]) + ') at node ' + pos[r] + ', goal ' +
        robot[2] + '; ' + robotStatus(r, t) + '. Click for its partial map.';
    });
    var totalRow = htmlEl('tr', null, null, body);
    htmlEl('td', { colspan: '4' }, 'team', totalRow);
    htmlEl('td', { 'class': 'r' }, fmt(costBefore[t]), totalRow);
    htmlEl('td', null, t >= T ? 'total ' + fmt(R.total_cost) : '', totalRow);
  }

  // ---------------------------------------------------------------- state changes

  function render() {
    drawDynamic(state.t, 0);
    var map = drawMap(state.t);
    updatePanel(state.t, map);
    updateEdgeHighlight();
  }

  function clampStep(t) {
    if (isNaN(t)) return 0;
    return Math.max(0, Math.min(T, t));
  }

  function setStep(t) {
    state.t = clampStep(t);
    render();
    writeHash();
  }

  function selectRobot(r) {
    state.robot = r >= 0 && r < N_ROBOTS ? r : -1;
    render();
    writeHash();
  }

  var lastHash = '';
  function writeHash() {
    var hash = '#step=' + state.t + (state.robot >= 0 ? '&robot=' + state.robot : '');
    if (hash === lastHash) return;
    lastHash = hash;
    try {
      history.replaceState(null, '', hash);
    } catch (e) {
      // Some browsers refuse replaceState on file:// pages; the page works without it.
    }
  }

  function readParams() {
    var params = {};
    [location.search, location.hash].forEach(function (part) {
      part.replace(/^[?#]/, '').split('&').forEach(function (pair) {
        if (!pair) return;
        var i = pair.indexOf('=');
        try {
          var key = decodeURIComponent(i < 0 ? pair : pair.slice(0, i));
          params[key] = decodeURIComponent(i < 0 ? '' : pair.slice(i + 1));
        } catch (e) {
          // A malformed escape (#robot=%E0) is ignored, the page still draws.
        }
      });
    });
    return params;
  }

  function applyParams() {
    var p = readParams();
    if (p.step !== undefined) state.t = p.step === 'end' || p.step === 'last' ? T : clampStep(parseInt(p.step, 10));
    if (p.robot !== undefined) {
      var r = parseInt(p.robot, 10);
      state.robot = r >= 0 && r < N_ROBOTS ? r : -1;
    }
    if (p.edge !== undefined) {
      var ends = p.edge.split(/[-,]/).map(function (x) { return parseInt(x, 10); });
      state.pinnedEdge = -1;
      S.edges.forEach(function (e, i) {
        if ((e[0] === ends[0] && e[1] === ends[1]) || (e[0] === ends[1] && e[1] === ends[0])) state.pinnedEdge = i;
      });
    }
    if (p.speed !== undefined && parseFloat(p.speed) > 0) state.speed = parseFloat(p.speed);
    return p;
  }

  // ---------------------------------------------------------------- playing

  var phaseStart = 0;
  function period() { return 1400 / state.speed; }

  function tick(now) {
    if (!state.playing) return;
    if (state.t >= T) { stop(); return; }
    if (!phaseStart) phaseStart = now;
    var elapsed = now - phaseStart, p = period(), hold = p * 0.4;
    if (elapsed >= p) {
      phaseStart = now;
      setStep(state.t + 1);
      if (state.t >= T) { stop(); return; }
    } else if (elapsed > hold) {
      drawDynamic(state.t, (elapsed - hold) / (p - hold));
    }
    requestAnimationFrame(tick);
  }

  function play() {
    if (T === 0) return;
    if (state.t >= T) setStep(0);
    state.playing = true;
    phaseStart = 0;
    updatePanel(state.t, mapAt(state.robot, state.t));
    requestAnimationFrame(tick);
  }

  function stop() {
    state.playing = false;
    render();
  }

  function toggle() { if (state.playing) stop(); else play(); }

  function stepBy(delta) {
    if (state.playing) state.playing = false;
    setStep(state.t + delta);
  }

  function button(id, action) {
    var b = document.getElementById(id);
    b.addEventListener('click', function () { action(); b.blur(); });
  }
  button('first', function () { stepBy(-T - 1); });
  button('prev', function () { stepBy(-1); });
  button('play', toggle);
  button('next', function () { stepBy(1); });
  button('last', function () { stepBy(T + 1); });
  var scrubber = document.getElementById('scrubber');
  scrubber.addEventListener('input', function () {
    state.playing = false;
    setStep(parseInt(scrubber.value, 10));
  });
  var speed = document.getElementById('speed');
  speed.addEventListener('change', function () { state.speed = parseFloat(speed.value) || 1; speed.blur(); });

  document.addEventListener('keydown', function (ev) {
    if (ev.target && ev.target.tagName === 'SELECT') return;
    if (ev.altKey || ev.ctrlKey || ev.metaKey) return;
    if (ev.key === 'ArrowLeft') { ev.preventDefault(); stepBy(-1); }
    else if (ev.key === 'ArrowRight') { ev.preventDefault(); stepBy(1); }
    else if (ev.key === ' ' || ev.key === 'Spacebar') { ev.preventDefault(); toggle(); }
    else if (ev.key === 'Home') { ev.preventDefault(); stepBy(-T - 1); }
    else if (ev.key === 'End') { ev.preventDefault(); stepBy(T + 1); }
  });
  window.addEventListener('hashchange', function () {
    if (location.hash === lastHash) return;
    applyParams();
    render();
  });

  // ---------------------------------------------------------------- start

  buildHead();
  buildSelect();
  buildLegend();
  var initial = applyParams();
  if (String(initial.speed) !== 'undefined') speed.value = String(state.speed);
  render();
  if (initial.play === '1' || initial.play === 'true') play();
})();
