// The chart's frame: where a point of the local world frame (metres, x east, y north) goes on the
// Leaflet map. In the simulator the map is the local frame itself (L.CRS.Simple, one unit = one
// metre, [lat, lng] = [y, x]); with a MAVLink boat it is latitude/longitude (Leaflet's default
// EPSG:3857) and local points are placed round the datum (the autopilot's EKF origin) with the same
// equirectangular tangent plane as usvdash/mavlink/frames.py, so they agree with GLOBAL_POSITION_INT.

const EARTH_RADIUS_M = 6378137.0;  // WGS-84 equatorial radius, as usvdash.mavlink.frames
const DEG = Math.PI / 180;

/** East and north metres -> [lat, lon] round `datum` ([lat0, lon0] degrees). */
export function localToLatLon(datum, x, y) {
  const [lat0, lon0] = datum;
  return [lat0 + y / EARTH_RADIUS_M / DEG, lon0 + x / (EARTH_RADIUS_M * Math.cos(lat0 * DEG)) / DEG];
}

/** The inverse of localToLatLon. */
export function latLonToLocal(datum, lat, lon) {
  const [lat0, lon0] = datum;
  return [(lon - lon0) * DEG * EARTH_RADIUS_M * Math.cos(lat0 * DEG), (lat - lat0) * DEG * EARTH_RADIUS_M];
}

/** [lat, lon] moved `dx` m east and `dy` m north (a few hundred metres at most: the tangent plane). */
export function offsetLatLon(latlon, dx, dy) {
  return localToLatLon(latlon, dx, dy);
}

export class ChartFrame {
  /** `crs` 'local' or 'latlon'; `datum` [lat, lon] or null (latlon only). */
  constructor(crs, datum) {
    this.geo = crs === 'latlon';
    this.datum = datum || null;
  }

  /** A local point as Leaflet [lat, lng]; null where it cannot be placed (latlon, no datum yet). */
  ll(x, y) {
    if (!this.geo) return [y, x];
    return this.datum ? localToLatLon(this.datum, x, y) : null;
  }

  /** A Leaflet lat/lng back in local metres; null without a datum. */
  local(lat, lng) {
    if (!this.geo) return [lng, lat];
    return this.datum ? latLonToLocal(this.datum, lat, lng) : null;
  }

  /** `here` ([lat, lng] of the boat on the map) moved dx east and dy north in metres. */
  offset(here, dx, dy) {
    return this.geo ? offsetLatLon(here, dx, dy) : [here[0] + dy, here[1] + dx];
  }
}
